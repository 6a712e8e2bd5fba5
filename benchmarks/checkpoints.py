"""What checkpointing costs (docs/campaigns.md): campaigns with and without a checkpoint store.

Run on demand (not part of the test suite)::

    python benchmarks/checkpoints.py              # about five minutes on two cores
    python benchmarks/checkpoints.py --repeats 1  # a first look

Each case runs the same work with no store, with a fresh store (every finished chunk written
as a Parquet unit) and resumed from that store (every chunk read back), alternating the
first two ``--repeats`` times in one process so that the machine's load hits both alike. It
prints the median wall times, the wall overhead of writing (fresh / none - 1: on a shared
machine its run-to-run noise is a few per cent), the seconds the command's process spent in
the store (keying, reading, writing: ``ChunkStore.seconds``) and their share of the wall
time, which is the cost itself without the noise, and the time of a resume relative to the
run. The cases: the plain simulation of the Khepera III (256-episode
chunks), a fault campaign (64-episode chunks, the smallest units an assessment writes),
warehouse_amr on its site map, and a whole quick assessment of the Khepera III.
"""

from __future__ import annotations

import argparse
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

from safetykit.budget import Options
from safetykit.pipeline import run
from safetykit.sensitivity.faults import declared_faults
from safetykit.sim import simulate
from safetykit.sim.campaign import simulate_variants
from safetykit.sim.checkpoint import ChunkStore
from safetykit.sim.engine import warm_up
from safetykit.sim.params import params_from_spec
from safetykit.spec import load_spec

Case = Callable[[ChunkStore | None], object]


def cases(workers: int) -> list[tuple[str, Case]]:
    khepera = load_spec("khepera3")
    warehouse = load_spec("warehouse_amr")
    base = params_from_spec(khepera)
    variants = [base] + [base.with_faults([(i, f)]) for i, f in declared_faults(khepera)]

    def plain(store):
        return simulate(khepera, seed=1, episodes=2048, workers=workers, checkpoints=store)

    def faults(store):
        return simulate_variants(variants, seed=1, episodes=128, workers=workers, checkpoints=store)

    def site(store):
        return simulate(warehouse, seed=1, episodes=256, workers=workers, checkpoints=store)

    def whole(store):
        options = Options(seed=1, quick=True, workers=workers, checkpoints=store)
        return run(khepera, options)

    return [
        ("khepera3 simulate, 2,048 episodes x 4 missions", plain),
        (f"khepera3 fault campaign, {len(variants)} variants x 128 episodes", faults),
        ("warehouse_amr on its site map, 256 episodes", site),
        ("assess khepera3 --quick (whole pipeline)", whole),
    ]


def timed(case: Case, store: ChunkStore | None) -> float:
    start = time.perf_counter()
    case(store)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    warm_up()
    rows = []
    for label, case in cases(args.workers):
        case(None)  # caches, routes, first-use costs
        none, fresh, resumed, spent, units = [], [], [], [], 0
        for _ in range(args.repeats):
            none.append(timed(case, None))
            with tempfile.TemporaryDirectory() as folder:
                store = ChunkStore(Path(folder))
                fresh.append(timed(case, store))
                spent.append(store.seconds)
                units = store.kept()
                resumed.append(timed(case, ChunkStore(Path(folder))))
        t0, t1, t2, ts = (statistics.median(x) for x in (none, fresh, resumed, spent))
        rows.append((label, units, t0, t1, t2, ts))
    print(f"checkpoint cost, {args.workers} workers, median of {args.repeats} alternating runs")
    print(
        f"{'case':<52} {'chunks':>6} {'none s':>7} {'kept s':>7} {'wall':>7} "
        f"{'store s':>7} {'share':>6} {'resume':>7}"
    )
    for label, units, t0, t1, t2, ts in rows:
        print(
            f"{label:<52} {units:>6} {t0:>7.2f} {t1:>7.2f} {t1 / t0 - 1:>+7.1%} "
            f"{ts:>7.2f} {ts / t1:>6.1%} {t2 / t0:>7.1%}"
        )


if __name__ == "__main__":
    main()
