"""The checkpoint store (docs/campaigns.md): a kept chunk reads back as the chunk that was run,
its key depends on the task's content only, and a run resumed from a store runs nothing
twice. Source of truth: a chunk's result depends only on its task (docs/simulator.md)."""

from __future__ import annotations

import dataclasses
import errno
import json
import subprocess
import sys

import numpy as np
import pytest

from safetykit import load_spec
from safetykit.errors import UsageError
from safetykit.sim import checkpoint, parallel
from safetykit.sim.batch import ChunkOutput, ChunkTask
from safetykit.sim.checkpoint import ChunkStore, open_run, task_key
from safetykit.sim.compiled import run_chunk
from safetykit.sim.params import params_from_spec


def assert_same_output(a: ChunkOutput, b: ChunkOutput) -> None:
    """Field by field, dtype and value, trajectories and worlds included."""
    for field in dataclasses.fields(ChunkOutput):
        x, y = getattr(a, field.name), getattr(b, field.name)
        if field.name == "trajectories":
            assert x.keys() == y.keys()
            for episode in x:
                for u, v in zip(x[episode][:2], y[episode][:2], strict=True):
                    assert u.dtype == v.dtype and u.shape == v.shape and np.array_equal(u, v)
                for name in ("circles", "boxes", "waypoints"):
                    u, v = getattr(x[episode][2], name), getattr(y[episode][2], name)
                    assert u.dtype == v.dtype and u.shape == v.shape and np.array_equal(u, v)
        elif x is None:
            assert y is None, field.name
        else:
            assert x.dtype == y.dtype and np.array_equal(x, y), field.name


@pytest.fixture(scope="module")
def khepera():
    return params_from_spec(load_spec("khepera3"))


def test_a_kept_chunk_reads_back_equal_trajectories_and_worlds_included(khepera, tmp_path):
    task = ChunkTask(khepera, 0, 7, np.arange(3, 8), None, (4, 6))
    output = run_chunk(task)
    assert set(output.trajectories) == {4, 6}
    store = ChunkStore(tmp_path / "x.run")
    key = task_key(task)
    store.put(key, task, output)
    store.flush()
    assert_same_output(output, ChunkStore(tmp_path / "x.run").get(key))
    assert store.written == 1


def test_a_site_chunk_with_movers_reads_back_equal(tmp_path):
    params = params_from_spec(load_spec("warehouse_amr"))
    task = ChunkTask(params, 0, 1, np.arange(2), None, (1,))
    output = run_chunk(task)
    assert output.person_in_occupied_cells is not None
    store = ChunkStore(tmp_path / "w.run")
    store.put(task_key(task), task, output)
    store.flush()
    assert_same_output(output, ChunkStore(tmp_path / "w.run").get(task_key(task)))


KEY_SCRIPT = """
import numpy as np
from safetykit import load_spec
from safetykit.sim.batch import ChunkTask
from safetykit.sim.checkpoint import task_key
from safetykit.sim.params import params_from_spec
print(task_key(ChunkTask(params_from_spec(load_spec("warehouse_amr")), 0, 3, np.arange(4), None)))
"""


def test_the_key_is_the_same_in_another_process():
    # Pickled, these params differ from process to process (the order of a set); the key
    # hashes content field by field, so a resumed process finds the units of the first.
    here = task_key(
        ChunkTask(params_from_spec(load_spec("warehouse_amr")), 0, 3, np.arange(4), None)
    )
    other = subprocess.run(
        [sys.executable, "-c", KEY_SCRIPT], capture_output=True, text=True, check=True
    )
    assert other.stdout.strip() == here


def test_the_key_follows_every_input_of_the_chunk(khepera):
    base = ChunkTask(khepera, 0, 3, np.arange(4), None)
    variants = [
        dataclasses.replace(base, seed=4),
        dataclasses.replace(base, mission=1),
        dataclasses.replace(base, episodes=np.arange(1, 5)),
        dataclasses.replace(base, sigma=np.full((4, khepera.sigma.size), 0.01)),
        dataclasses.replace(base, record=(0,)),
        dataclasses.replace(base, latent=np.zeros((4, 3))),
        dataclasses.replace(base, params=dataclasses.replace(khepera, tau=khepera.tau * 1.5)),
    ]
    keys = {task_key(t) for t in variants}
    assert len(keys) == len(variants) and task_key(base) not in keys
    assert task_key(dataclasses.replace(base, episodes=np.arange(4))) == task_key(base)


def test_a_resumed_run_reads_every_chunk_back_and_runs_none(khepera, tmp_path, monkeypatch):
    tasks = [ChunkTask(khepera, 0, 5, np.arange(i, i + 3), None) for i in range(0, 9, 3)]
    store = ChunkStore(tmp_path / "r.run")
    first = parallel.run_tasks(tasks, 1, checkpoints=store)
    assert store.written == 3

    def no_run(task):
        raise AssertionError("a kept chunk was run again")

    monkeypatch.setattr(parallel, "run_chunk", no_run)
    again = ChunkStore(tmp_path / "r.run")
    advanced = []
    second = parallel.run_tasks(tasks, 1, progress=advanced.append, checkpoints=again)
    assert again.reused == 3 and again.written == 0 and sum(advanced) == 9
    for a, b in zip(first, second, strict=True):
        assert_same_output(a, b)


def test_chunks_share_a_file_and_each_reads_back_as_itself(khepera, tmp_path):
    tasks = [ChunkTask(khepera, m, 5, np.arange(i, i + 3), None) for m in (0, 1) for i in (0, 3)]
    outputs = parallel.run_tasks(tasks, 1, checkpoints=ChunkStore(tmp_path / "s.run"))
    again = ChunkStore(tmp_path / "s.run")
    assert len(list(again.units.glob("*.parquet"))) == 1 and again.kept() == 4
    for task, output in zip(tasks, outputs, strict=True):
        assert_same_output(output, again.get(task_key(task)))


def test_a_torn_unit_is_run_again(khepera, tmp_path):
    task = ChunkTask(khepera, 0, 5, np.arange(3), None)
    store = ChunkStore(tmp_path / "t.run")
    parallel.run_tasks([task], 1, checkpoints=store)
    (unit,) = store.units.glob("*.parquet")
    data = unit.read_bytes()
    unit.write_bytes(data[: len(data) // 2])
    again = ChunkStore(tmp_path / "t.run")
    assert again.kept() == 0 and not unit.exists()
    (output,) = parallel.run_tasks([task], 1, checkpoints=again)
    assert again.written == 1 and again.kept() == 1
    assert_same_output(output, run_chunk(task))


def test_an_interrupted_batch_keeps_the_chunks_that_finished(khepera, tmp_path, monkeypatch):
    tasks = [ChunkTask(khepera, 0, 5, np.arange(i, i + 2), None) for i in (0, 2, 4)]
    real, calls = parallel.run_chunk, []

    def third_is_interrupted(task):
        calls.append(task)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return real(task)

    monkeypatch.setattr(parallel, "run_chunk", third_is_interrupted)
    with pytest.raises(KeyboardInterrupt):
        parallel.run_tasks(tasks, 1, checkpoints=ChunkStore(tmp_path / "i.run"))
    assert ChunkStore(tmp_path / "i.run").kept() == 2


def test_a_failed_write_keeps_the_earlier_units_and_leaves_no_temporary(
    khepera, tmp_path, monkeypatch
):
    tasks = [ChunkTask(khepera, 0, 5, np.arange(i, i + 2), None) for i in (0, 2)]
    store = ChunkStore(tmp_path / "f.run")
    parallel.run_tasks(tasks[:1], 1, checkpoints=store)  # one unit on disk
    real = checkpoint.write_units

    def full_disk(path, items):
        path.write_bytes(b"half")
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(checkpoint, "write_units", full_disk)
    with pytest.raises(UsageError, match="No space left on device.*1 finished chunks.*--resume"):
        parallel.run_tasks(tasks, 1, checkpoints=store)
    monkeypatch.setattr(checkpoint, "write_units", real)
    assert [p.suffix for p in store.units.iterdir()] == [".parquet"]
    assert ChunkStore(tmp_path / "f.run").get(task_key(tasks[0])) is not None


IDENTITY = {"spec_sha256": "ab" * 32, "options": {"seed": 1, "quick": True}}


def test_an_unfinished_run_is_never_discarded_without_resume(tmp_path):
    open_run(tmp_path / "s.run", IDENTITY, resume=False)
    with pytest.raises(UsageError, match="unfinished run.*--resume"):
        open_run(tmp_path / "s.run", IDENTITY, resume=False)
    assert open_run(tmp_path / "s.run", IDENTITY, resume=True).folder == tmp_path / "s.run"


def test_resuming_with_other_inputs_names_what_differs(tmp_path):
    open_run(tmp_path / "s.run", IDENTITY, resume=False)
    edited = {**IDENTITY, "options": {"seed": 2, "quick": True}}
    with pytest.raises(UsageError) as caught:
        open_run(tmp_path / "s.run", edited, resume=True)
    message = str(caught.value)
    assert "options" in message and "spec_sha256" not in message
    assert '"seed": 1' in message and '"seed": 2' in message
    manifest = json.loads((tmp_path / "s.run" / checkpoint.MANIFEST).read_text())
    assert manifest["format"] == checkpoint.MANIFEST_FORMAT


def test_a_folder_that_cannot_be_made_is_one_usage_error(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("")
    with pytest.raises(UsageError, match="cannot keep checkpoints"):
        open_run(blocker / "s.run", IDENTITY, resume=False)
