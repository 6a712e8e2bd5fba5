"""Injected fault modes (docs/sensors.md, "Fault modes"): resolution and per-block processes.

A fault campaign activates one ``sensors[i].faults`` entry at a time through
:meth:`SimParams.with_faults <safetykit.sim.params.SimParams.with_faults>`. Each active fault
is on from step ``start = ceil(onset / tau)`` to ``end = start + ceil(duration / tau)`` (or
the end of the episode), the same integer window in the engine and the reference stepping:

- ``noise``: a zero-mean AR(1) error ``x_t = a x_{t-1} + sqrt(1 - a^2) sigma w_t``,
  ``a = exp(-tau / correlation_time)`` (0 = white), stationary from its first step;
- ``bias``: ``value``; ``drift``: ``rate (t - start) tau``; both added like the noise, in
  metres (to the distance) or raw units (to the value);
- ``stuck``: the delivered value frozen at ``value`` (a distance in metres is passed through
  the sensor's table first, without noise);
- ``dropout``: no return (the value at the maximum range) when a latent AR(1) standard
  normal with the fault's correlation time falls below ``Phi^-1(p)``: probability ``p`` at
  every cycle, losses as persistent as the correlation time says;
- ``blind``: a contiguous block of ``max(1, round(fraction * rays))`` of the sensor's rays,
  placed at ``position`` across its field of view, gives no return (handled per ray by the
  sensing, see :func:`blind_rays`).

Random draws come from the episode's own ``fault`` seed sequence, one stream per process
(:class:`FaultState`), so a noise or dropout on a sensor sees the same draws in every
campaign (common random numbers) and the nominal streams are untouched.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.special import ndtri

from safetykit.errors import DomainError

#: Step index meaning "never ends".
FOREVER = 2**62


@dataclass(frozen=True)
class ActiveFault:
    """One injected fault: the sensor index and its spec entry."""

    sensor: int
    fault: object

    @property
    def mode(self) -> str:
        return self.fault.mode  # type: ignore[attr-defined]


def window(fault, tau: float) -> tuple[int, int]:
    """``(start, end)`` duty-cycle indices of a fault's active window, end exclusive."""
    start = int(math.ceil(fault.onset / tau - 1e-9))
    if fault.duration is None:
        return start, FOREVER
    return start, start + max(1, int(math.ceil(fault.duration / tau - 1e-9)))


def blind_rays(count: int, fraction: float, position: float) -> np.ndarray:
    """Indices (within the sensor, right edge first) of the rays a blind sector covers."""
    n = min(count, max(1, int(round(fraction * count))))
    first = int(round(position * (count - n)))
    return np.arange(first, first + n)


def check_faults(faults, n_sensors: int) -> None:
    """At most one fault of each mode per sensor (two noises would share their draws)."""
    seen = set()
    for f in faults:
        if not 0 <= f.sensor < n_sensors:
            raise DomainError(f"fault on sensor {f.sensor}: no such sensor")
        key = (f.sensor, f.mode)
        if key in seen:
            raise DomainError(f"two {f.mode} faults on sensor {f.sensor}: combine them into one")
        seen.add(key)


class FaultState:
    """One episode's fault processes: their generators and AR(1) states across blocks.

    Each random process has its own stream, spawned from the episode's ``fault`` seed
    sequence with key ``sensor`` (noise) or ``sensors + sensor`` (dropout latent), created
    when first used: a fault draws only its own normals, and every campaign that injects a
    noise (or dropout) into sensor ``i`` sees the same draws.
    """

    __slots__ = ("seq", "rngs", "state")

    def __init__(self, seq: np.random.SeedSequence) -> None:
        self.seq = seq
        self.rngs: dict[int, np.random.Generator] = {}
        self.state: dict[int, float] = {}  # last value of each persistent process

    def normals(self, column: int, steps: int) -> np.ndarray:
        """The next ``steps`` standard normals of process ``column``."""
        rng = self.rngs.get(column)
        if rng is None:
            key = (*self.seq.spawn_key, column)
            child = np.random.SeedSequence(self.seq.entropy, spawn_key=key)
            rng = self.rngs[column] = np.random.Generator(np.random.PCG64(child))
        return rng.standard_normal(steps)


def _ar_coefficient(correlation_time: float, tau: float) -> float:
    return math.exp(-tau / correlation_time) if correlation_time > 0.0 else 0.0


def _process(states: list[FaultState], column: int, a: float, steps: int) -> np.ndarray:
    """``(episodes, steps)`` stationary AR(1) standard normals of one process, continuing
    each episode's state (``a = 0``: white)."""
    w = np.stack([st.normals(column, steps) for st in states])
    if a > 0.0:
        gain = math.sqrt(1.0 - a * a)
        for k, st in enumerate(states):
            if column in st.state:
                w[k, 0] = a * st.state[column] + gain * w[k, 0]
        for s in range(1, steps):
            w[:, s] = a * w[:, s - 1] + gain * w[:, s]
        for k, st in enumerate(states):
            st.state[column] = float(w[k, -1])
    return w


def fault_block(params, states: list[FaultState], t0: int, steps: int):
    """Additive errors and overrides of the active faults for ``steps`` cycles from ``t0``.

    Returns
    -------
    add_m, add_raw, override
        ``(episodes, steps, sensors)``: additive errors in metres and raw units, and the
        delivered value of a stuck or dropped-out sensor (NaN where neither).
    """
    n, e = params.n_sensors, len(states)
    add_m, add_raw = np.zeros((e, steps, n)), np.zeros((e, steps, n))
    override = np.full((e, steps, n), np.nan)
    t = t0 + np.arange(steps)
    for f in sorted(params.faults, key=lambda f: f.mode == "stuck"):  # stuck wins over dropout
        start, end = window(f.fault, params.tau)
        on = (t >= start) & (t < end)
        i, spec_fault = f.sensor, f.fault
        target = add_raw if getattr(spec_fault, "units", "m") == "raw" else add_m
        if f.mode == "noise":  # drawn whether on or not: the process runs from the start
            a = _ar_coefficient(spec_fault.correlation_time, params.tau)
            x = _process(states, i, a, steps)
            target[:, on, i] += spec_fault.sigma * x[:, on]
        elif f.mode == "dropout":
            a = _ar_coefficient(spec_fault.correlation_time, params.tau)
            lost = on[None, :] & (_process(states, n + i, a, steps) < ndtri(spec_fault.p))
            override[:, :, i] = np.where(lost, params.sensor_far_value[i], override[:, :, i])
        elif not on.any():
            continue
        elif f.mode == "bias":
            target[:, on, i] += spec_fault.value
        elif f.mode == "drift":
            target[:, on, i] += spec_fault.rate * ((t[on] - start) * params.tau)
        elif f.mode == "stuck":
            override[:, on, i] = stuck_value(params, i, spec_fault)
    return add_m, add_raw, override


def stuck_value(params, sensor: int, fault) -> float:
    """The delivered value of a stuck sensor, in its output units (clipped to their range)."""
    ins = params.instruments
    j = int(params.sensor_ray_start[sensor])
    value = float(fault.value)
    if fault.units == "m" and ins.lookup[j]:
        rows = ins.lut[ins.lut_start[j] : ins.lut_start[j] + ins.lut_n[j]]
        x = rows[:, 0]
        d = min(max(value, x[0]), x[-1])
        k = int(np.clip(np.searchsorted(x, d, side="right") - 1, 0, x.shape[0] - 2))
        value = float(rows[k, 1] + (d - x[k]) * rows[k, 2])
    return float(min(max(value, ins.out_lo[j]), ins.out_hi[j]))


def blind_mask(params) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Per ray: blind flag and its window ``(start, end)`` (steps), from the active faults."""
    n = params.n_rays
    flag, start, end = np.zeros(n), np.zeros(n), np.zeros(n)
    for f in params.faults:
        if f.mode != "blind":
            continue
        first = int(params.sensor_ray_start[f.sensor])
        count = int(params.sensor_ray_count[f.sensor])
        rays = first + blind_rays(count, f.fault.fraction, f.fault.position)
        s, e = window(f.fault, params.tau)
        flag[rays], start[rays], end[rays] = 1.0, float(s), float(e)
    return flag, start, end
