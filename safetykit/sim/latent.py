"""An episode's randomness as one standard-normal latent vector (docs/rare-events.md).

The production path draws each episode from its five generators (``SeedSequence([seed,
mission, episode])``, :mod:`safetykit.sim.batch`). A rare-event sampler needs the same
episode as a deterministic function of a point ``u`` of a fixed-dimensional standard-normal
space, so that it can move through that space. :func:`latent_layout` fixes, per mission, which
coordinates of ``u`` feed which draw:

- ``world.endpoints``, ``world.count``, ``world.sizes``, ``world.positions``,
  ``world.relocation``: the placement steps of :func:`safetykit.sim.world.generate_world`,
  each its own section (obstacle ``j``'s size is always coordinate ``j`` of ``world.sizes``,
  sized for a capped obstacle count);
- ``control``: one uniform per duty cycle (the trap escape headings);
- ``noise``: ``steps x sensors`` normals of the nominal errors (row ``t`` at step ``t``);
- ``response``: ``steps x rays`` normals of the measurement models' own noise;
- ``fault.<column>``: ``steps`` normals of each injected noise or dropout process;

``steps`` is the mission's timeout rounded up to whole blocks of
:data:`~safetykit.sim.batch.BLOCK_STEPS`. A :class:`LatentSource` stands in for a
:class:`numpy.random.Generator` and maps its coordinates by inverse transforms: uniforms as
``Phi(u)``, normals as ``u``, Poisson and gamma variates by their inverse CDFs
(``scipy.stats.poisson.ppf``, ``scipy.special.gammainccinv``), a weighted choice by the inverse of
its CDF. The world generator, the error filter, the response and fault draws consume it exactly as
they consume a generator, so the engine and the reference stepping run the same code on it.

A section that runs out (more start redraws or relocations than slots, a Poisson count above
the cap) continues from a generator seeded by a hash of the whole ``u`` and the section's
name: deterministic in ``u``, and independent of the section's slots. The distribution of an
episode with ``u ~ N(0, I)`` is therefore exactly that of the production path (a test checks
it within Monte Carlo bounds); the episodes themselves differ, since ``u`` is not the
production streams' draws. Nothing here touches the production path.
"""

from __future__ import annotations

import hashlib
import math
from dataclasses import dataclass

import numpy as np
from scipy import special, stats

from safetykit.errors import DomainError
from safetykit.sim.faultmodes import FaultState
from safetykit.sim.params import BLOCK_STEPS, SimParams, noise_needed

#: Start redraws of a random mission held in ``world.endpoints`` (2 + 64 coordinates each).
ENDPOINT_SLOTS = 4
#: Largest float below 1: ``Phi(u)`` is clipped to ``[0, ONE_BELOW]``, like ``random()``.
ONE_BELOW = 1.0 - 2.0**-53


@dataclass(frozen=True)
class LatentLayout:
    """Where each draw of one mission's episodes sits in ``u``.

    Attributes
    ----------
    sections
        ``(name, start, length)`` in order; they tile ``[0, dim)``.
    steps
        Duty cycles covered by the per-step sections (the timeout in whole blocks).
    obstacle_cap
        Obstacles whose size and position have their own coordinates.
    """

    sections: tuple[tuple[str, int, int], ...]
    steps: int
    obstacle_cap: int

    @property
    def dim(self) -> int:
        return sum(length for _, _, length in self.sections)

    def span(self, name: str) -> tuple[int, int]:
        """``(start, stop)`` of a section, ``(0, 0)`` when the layout has none of that name."""
        for section, start, length in self.sections:
            if section == name:
                return start, start + length
        return 0, 0


def obstacle_cap(params: SimParams) -> int:
    """The fixed count, or the mean plus about six standard deviations of a random count."""
    mean = params.obstacle_count
    if params.count_fixed:
        return int(round(mean))
    var = mean if params.clustering_k is None else mean + mean * mean / params.clustering_k
    return int(math.ceil(mean + 6.0 * math.sqrt(var))) + 1


def _cells(params: SimParams) -> int:
    """Cells of the clustered placement (:func:`safetykit.sim.world._positions`)."""
    cell = 4.0 * (params.mean_radius + params.r_yellow)
    nx = min(max(int(round(params.arena_w / cell)), 1), 50)
    ny = min(max(int(round(params.arena_h / cell)), 1), 50)
    return nx * ny


def latent_layout(params: SimParams, mission: int) -> LatentLayout:
    """The latent layout of a mission's episodes (module docstring)."""
    steps = -(-params.max_steps(mission) // BLOCK_STEPS) * BLOCK_STEPS
    cap = obstacle_cap(params)
    place = 2 * cap if params.clustering_k is None else _cells(params) + 3 * cap
    random_mission = params.missions[mission].waypoints is None
    sizes = [
        ("world.endpoints", ENDPOINT_SLOTS * 66 if random_mission else 0),
        ("world.count", 0 if params.count_fixed else 2),
        ("world.sizes", cap),
        ("world.positions", place),
        ("world.relocation", place),
        ("control", steps),
        ("noise", steps * params.n_sensors if noise_needed(params, params.sigma) else 0),
        ("response", steps * params.n_rays if params.instruments.response_noise else 0),
    ]
    n = params.n_sensors
    for f in params.faults:
        if f.mode in ("noise", "dropout"):
            sizes.append((f"fault.{f.sensor if f.mode == 'noise' else n + f.sensor}", steps))
    sections, start = [], 0
    for name, length in sizes:
        if length:
            sections.append((name, start, length))
            start += length
    return LatentLayout(tuple(sections), steps, cap)


def spill_seed(row: np.ndarray, key: str) -> np.random.SeedSequence:
    """The seed of the draws of a latent point ``row`` that no coordinate holds (a section's
    overflow, the movers), named by ``key``: a hash of the whole point and the key, so they
    are a deterministic function of the point and independent of its coordinates' values."""
    digest = hashlib.blake2b(np.ascontiguousarray(row, dtype=float).tobytes(), digest_size=16)
    digest.update(key.encode())
    return np.random.SeedSequence(int.from_bytes(digest.digest(), "little"))


class LatentSource:
    """A generator-like view of a slice of ``u``, consumed in order (module docstring).

    Implements the calls the simulator makes of a :class:`numpy.random.Generator`:
    ``random``, ``uniform``, ``standard_normal`` (``out`` and ``dtype`` too), ``poisson``,
    ``gamma`` and ``choice`` (with or without ``p``). Past the slice's end the draws come from
    the overflow generator ``key`` names (seeded by a hash of ``row`` and ``key``).
    """

    __slots__ = ("values", "pos", "row", "key", "spill")

    def __init__(self, values: np.ndarray, row: np.ndarray, key: str) -> None:
        self.values, self.pos, self.row, self.key = values, 0, row, key
        self.spill: np.random.Generator | None = None

    def normals(self, n: int) -> np.ndarray:
        """The next ``n`` standard normals (a copy)."""
        take = self.values[self.pos : self.pos + n]
        self.pos += take.shape[0]
        if take.shape[0] == n:
            return np.array(take, dtype=float)
        if self.spill is None:
            self.spill = np.random.Generator(np.random.PCG64(spill_seed(self.row, self.key)))
        return np.concatenate([take, self.spill.standard_normal(n - take.shape[0])])

    def _draw(self, size, transform):
        n = 1 if size is None else int(np.prod(size))
        out = transform(self.normals(n))
        return out[0] if size is None else out.reshape(size)

    def standard_normal(self, size=None, dtype=np.float64, out=None):
        if out is not None:
            out[...] = self.normals(out.size).reshape(out.shape)
            return out
        value = self._draw(size, lambda z: z)
        return value if size is None else value.astype(dtype)

    def random(self, size=None):
        return self._draw(size, lambda z: np.minimum(special.ndtr(z), ONE_BELOW))

    def uniform(self, low=0.0, high=1.0, size=None):
        return low + (high - low) * self.random(size)

    def poisson(self, lam=1.0, size=None):
        q = self.random(size)
        return np.maximum(stats.poisson.ppf(q, lam), 0).astype(np.int64)

    def gamma(self, shape, scale=1.0, size=None):
        return self._draw(size, lambda z: scale * special.gammainccinv(shape, special.ndtr(-z)))

    def choice(self, a, size=None, replace=True, p=None):
        if not replace:
            raise NotImplementedError("LatentSource.choice draws with replacement only")
        n = int(a)
        q = self.random(size)
        if p is None:
            return np.minimum((np.asarray(q) * n).astype(np.int64), n - 1)
        cdf = np.cumsum(p)
        return np.minimum(np.searchsorted(cdf / cdf[-1], q, side="right"), n - 1)


class WorldSource:
    """The world generator's source: ``part(name)`` is the section of one placement step."""

    __slots__ = ("parts",)

    def __init__(self, parts: dict[str, LatentSource]) -> None:
        self.parts = parts

    def part(self, name: str) -> LatentSource:
        return self.parts[name]


class LatentFaultState(FaultState):
    """:class:`~safetykit.sim.faultmodes.FaultState` whose processes read ``fault.<column>``."""

    __slots__ = ("sources",)

    def __init__(self, sources: dict[int, LatentSource]) -> None:
        super().__init__(np.random.SeedSequence(0))
        self.sources = sources

    def normals(self, column: int, steps: int) -> np.ndarray:
        return self.sources[column].normals(steps)


def sources(layout: LatentLayout, row: np.ndarray) -> dict[str, LatentSource]:
    """One :class:`LatentSource` per section name (and the per-step ones) for a point ``row``.

    Every name the simulator asks for exists; a section absent from the layout is an empty
    slice, so its draws come from its overflow generator.
    """
    names = (
        "world.endpoints",
        "world.count",
        "world.sizes",
        "world.positions",
        "world.relocation",
        "control",
        "noise",
        "response",
    )
    found = {name for name, _, _ in layout.sections}
    out = {}
    for name in (*names, *sorted(found - set(names))):
        lo, hi = layout.span(name)
        out[name] = LatentSource(row[lo:hi], row, name)
    return out


def check_rows(layout: LatentLayout, u: np.ndarray) -> np.ndarray:
    """``u`` as a float ``(k, dim)`` array of finite values, or :class:`DomainError`."""
    u = np.asarray(u, dtype=float)
    if u.ndim != 2 or u.shape[1] != layout.dim:
        raise DomainError(f"latent points must have shape (k, {layout.dim}), got {u.shape}")
    if not np.all(np.isfinite(u)):
        raise DomainError("latent points must be finite")
    return u
