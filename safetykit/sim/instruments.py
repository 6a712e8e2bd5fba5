"""Measurement models as arrays, and the numpy reference of what a sensor delivers.

:func:`pack_instruments` resolves every sensor's ``response`` (docs/sensors.md) into per-ray
arrays and one table of lookup rows shared by identical tables; :func:`deliver` turns true
distances into delivered values and the controller's distance estimates, in this order per
ray (the compiled kernel, :mod:`safetykit.sim.kernels`, does the same operations in
the same order, so it agrees with the reference stepping to the last bit):

1. ``d_m = d + e_m``: the true distance plus the metre-unit errors (nominal and fault);
2. the response: ``range``/``range_proportional``: ``v = d_m + (a + d (b + c d)) z``;
   ``lookup_table``: ``y = T(d_m)`` (linear between rows, flat beyond the ends) and
   ``v = y + (rel(d_m) y) z``, Webots' relative noise; ``z`` is one standard normal per ray
   and cycle;
3. ``v += e_raw`` (raw-unit errors), clipped to the response's output range ([0, range] in
   metres, the table's value range for a lookup table), quantised to ``quantisation`` by
   ``floor(v / q + 0.5) q`` and clipped again;
4. no return (a true distance below ``min_range``, a blind ray, a dropout) delivers the
   value at the maximum range, ``T(range)`` or ``range``; a stuck sensor delivers its frozen
   value;
5. the controller's distance estimate: ``v`` itself in metres, or the table read backwards
   (``T^-1``, linear between rows; a value at or beyond ``T(range)`` means nothing seen, the
   range). Thresholds compared with the estimate are the zone radii mapped through the table,
   since the table is strictly monotone.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from safetykit.spec.sensors import raw_per_metre, table_value

RANGE, LOOKUP = 0, 1


@dataclass(frozen=True, eq=False)
class Instruments:
    """Per-ray measurement models (shape ``(rays,)`` unless stated).

    Attributes
    ----------
    lookup
        1 for a lookup-table ray, 0 for a metre-valued one.
    noise_a, noise_b, noise_c
        range_proportional noise ``a + b d + c d^2`` [m, -, 1/m] (0 for the others).
    quant
        Quantisation step [output unit]; 0 = none.
    min_range
        Nearer true distances give no return [m].
    lut_start, lut_n
        First row and row count of the ray's table in ``lut`` / ``ilut`` (0 rows: none).
    lut
        ``(rows, 5)``: distance [m], value [raw], slope [raw/m], relative noise [-], its slope
        [1/m] (the last two of a row are those of the segment starting there).
    ilut
        ``(rows, 3)``: value ascending [raw], its distance [m], d distance / d value [m/raw].
    far_value
        What a no return delivers: ``T(range)`` or the range [output unit].
    far_sign
        +1: a value <= ``far_value`` means nothing seen (decreasing table); -1: >= (an
        increasing table); 0: metre-valued.
    out_lo, out_hi
        Output range of the delivered value [output unit].
    webots_l, webots_r
        Webots Braitenberg wheel weights of the ray (the sensor's steering divided by its
        rays; 0 unless ``controller.braitenberg`` applies to it) [-].
    error_raw
        ``(sensors,)`` True where the nominal ``error`` is in raw units.
    raw_per_metre
        ``(sensors,)`` |slope| of the table at the yellow threshold (1 for metres): converts a
        range-equivalent sigma into the sensor's own units.
    response_noise
        Some ray has response noise (a standard normal per ray and cycle is drawn).
    shaped
        Some ray needs more than ``clip(d + e, 0, range)`` (a table, noise, quantisation or a
        minimum range).
    """

    lookup: np.ndarray
    noise_a: np.ndarray
    noise_b: np.ndarray
    noise_c: np.ndarray
    quant: np.ndarray
    min_range: np.ndarray
    lut_start: np.ndarray
    lut_n: np.ndarray
    lut: np.ndarray
    ilut: np.ndarray
    far_value: np.ndarray
    far_sign: np.ndarray
    out_lo: np.ndarray
    out_hi: np.ndarray
    webots_l: np.ndarray
    webots_r: np.ndarray
    error_raw: np.ndarray
    raw_per_metre: np.ndarray
    response_noise: bool
    shaped: bool

    @property
    def webots(self) -> bool:
        """Some ray drives Webots' Braitenberg wheel speeds."""
        return bool(np.any(self.webots_l != 0.0) or np.any(self.webots_r != 0.0))


def _table_rows(table) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(table, dtype=float)
    x, y, rel = t[:, 0], t[:, 1], t[:, 2]
    slope = np.append(np.diff(y) / np.diff(x), 0.0)
    rel_slope = np.append(np.diff(rel) / np.diff(x), 0.0)
    order = np.argsort(y)
    ys, xs = y[order], x[order]
    inverse = np.append(np.diff(xs) / np.diff(ys), 0.0)
    return np.stack([x, y, slope, rel, rel_slope], axis=1), np.stack([ys, xs, inverse], axis=1)


def pack_instruments(spec, ray_sensor: np.ndarray, body_radius: float) -> Instruments:
    """Resolve every sensor's response into per-ray arrays (identical tables stored once)."""
    n = ray_sensor.shape[0]
    cols = {
        k: np.zeros(n)
        for k in (
            "noise_a",
            "noise_b",
            "noise_c",
            "quant",
            "min_range",
            "far_value",
            "far_sign",
            "out_lo",
            "out_hi",
            "webots_l",
            "webots_r",
        )
    }
    lookup = np.zeros(n, dtype=np.int64)
    lut_start, lut_n = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
    tables: dict[tuple, int] = {}
    luts, iluts = [np.zeros((0, 5))], [np.zeros((0, 3))]
    braitenberg = spec.controller.braitenberg
    for j, i in enumerate(ray_sensor):
        sensor = spec.sensors[int(i)]
        response = sensor.response
        cols["quant"][j], cols["min_range"][j] = response.quantisation, response.min_range
        if response.kind == "lookup_table":
            key = tuple(map(tuple, response.table))
            if key not in tables:
                tables[key] = sum(t.shape[0] for t in luts)
                rows, inverse = _table_rows(response.table)
                luts.append(rows)
                iluts.append(inverse)
            lookup[j], lut_start[j], lut_n[j] = LOOKUP, tables[key], len(response.table)
            values = [row[1] for row in response.table]
            cols["far_value"][j] = table_value(response.table, sensor.range)
            cols["far_sign"][j] = 1.0 if values[-1] < values[0] else -1.0
            cols["out_lo"][j], cols["out_hi"][j] = min(values), max(values)
            if braitenberg is not None and sensor.steering is not None:
                cols["webots_l"][j] = sensor.steering[0] / sensor.rays
                cols["webots_r"][j] = sensor.steering[1] / sensor.rays
        else:
            if response.kind == "range_proportional":
                cols["noise_a"][j], cols["noise_b"][j] = response.a, response.b
                cols["noise_c"][j] = response.c
            cols["far_value"][j], cols["out_hi"][j] = sensor.range, sensor.range
    lut, ilut = np.concatenate(luts), np.concatenate(iluts)
    has_rel = bool(np.any(lut[:, 3] != 0.0)) if lut.size else False
    noisy = has_rel or bool(np.any(cols["noise_a"] + cols["noise_b"] + cols["noise_c"] > 0))
    shaped = noisy or bool(
        np.any(lookup) or np.any(cols["quant"] > 0) or np.any(cols["min_range"] > 0)
    )
    return Instruments(
        lookup=lookup,
        lut_start=lut_start,
        lut_n=lut_n,
        lut=lut,
        ilut=ilut,
        error_raw=np.array([s.error.units == "raw" for s in spec.sensors]),
        raw_per_metre=np.array(
            [
                raw_per_metre(s, body_radius, spec.zones.yellow) if s.error.units == "raw" else 1.0
                for s in spec.sensors
            ]
        ),
        response_noise=noisy,
        shaped=shaped,
        **cols,
    )


# ----------------------------------------------------------------------------- numpy reference
def _segments(xs: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Index k of the table segment ``[xs[k], xs[k + 1])`` of each value (clamped)."""
    return np.clip(np.searchsorted(xs, values, side="right") - 1, 0, xs.shape[0] - 2)


def forward(d_m: np.ndarray, rows: np.ndarray, noisy: bool):
    """Table value and relative noise at distances ``d_m`` (any shape) [raw, -]; at or
    beyond the last row exactly that row's value and noise (flat)."""
    x = rows[:, 0]
    beyond = d_m >= x[-1]
    dc = np.where(beyond, x[0], np.maximum(d_m, x[0]))
    k = _segments(x, dc)
    step = dc - x[k]
    y = np.where(beyond, rows[-1, 1], rows[k, 1] + step * rows[k, 2])
    rel = np.where(beyond, rows[-1, 3], rows[k, 3] + step * rows[k, 4]) if noisy else None
    return y, rel


def inverse(value: np.ndarray, irows: np.ndarray) -> np.ndarray:
    """The distance of each value, the table read backwards (clamped to its ends) [m]."""
    ys = irows[:, 0]
    vc = np.minimum(np.maximum(value, ys[0]), ys[-1])
    k = _segments(ys, vc)
    return irows[k, 1] + (vc - ys[k]) * irows[k, 2]


def deliver(true, err_m, err_raw, z, no_return, override, params):
    """Delivered values and the controller's distance estimates (module docstring).

    Parameters
    ----------
    true
        ``(episodes, rays)`` true distances, capped at the range [m].
    err_m, err_raw
        ``(episodes, sensors)`` additive errors in metres and raw units, or ``None``.
    z
        ``(episodes, rays)`` standard normals of the response noise, or ``None``.
    no_return
        ``(episodes, rays)`` bool (blind rays, dropouts), or ``None``.
    override
        ``(episodes, sensors)`` stuck values (NaN: not stuck), or ``None``.

    Returns
    -------
    value, estimate
        ``(episodes, rays)``: what the sensor delivers [output unit] and the distance the
        controller reads from it [m].
    """
    ins: Instruments = params.instruments
    owner = params.ray_sensor
    if not ins.shaped and err_raw is None and no_return is None and override is None:
        if err_m is None:
            return true, true
        value = np.clip(true + err_m[:, owner], 0.0, params.ray_range)
        return value, value
    d_m = true if err_m is None else true + err_m[:, owner]
    value = d_m.copy()
    metric = ins.lookup == RANGE
    if z is not None:
        sd = ins.noise_a + true * (ins.noise_b + ins.noise_c * true)
        value = np.where(metric, d_m + sd * z, value)
    for start in np.unique(ins.lut_start[~metric]):
        cols = np.flatnonzero((ins.lut_start == start) & ~metric)
        rows = ins.lut[start : start + ins.lut_n[cols[0]]]
        y, rel = forward(d_m[:, cols], rows, z is not None)
        value[:, cols] = y if z is None else y + (rel * y) * z[:, cols]
    if err_raw is not None:
        value = value + err_raw[:, owner]
    value = np.minimum(np.maximum(value, ins.out_lo), ins.out_hi)
    q = ins.quant
    if np.any(q > 0.0):
        safe = np.where(q > 0.0, q, 1.0)
        value = np.where(q > 0.0, np.floor(value / safe + 0.5) * safe, value)
        value = np.minimum(np.maximum(value, ins.out_lo), ins.out_hi)
    lost = true < ins.min_range
    if no_return is not None:
        lost = lost | no_return
    value = np.where(lost, ins.far_value, value)
    if override is not None:
        stuck = override[:, owner]
        value = np.where(np.isnan(stuck), value, stuck)
    estimate = value.copy()
    for start in np.unique(ins.lut_start[~metric]):
        cols = np.flatnonzero((ins.lut_start == start) & ~metric)
        irows = ins.ilut[start : start + ins.lut_n[cols[0]]]
        back = np.minimum(np.maximum(inverse(value[:, cols], irows), 0.0), params.ray_range[cols])
        far = ins.far_sign[cols] * (value[:, cols] - ins.far_value[cols]) <= 0.0
        estimate[:, cols] = np.where(far, params.ray_range[cols], back)
    return value, estimate


def decision_distance(true: np.ndarray, params) -> np.ndarray:
    """``min(true, exit + r_Y)``: where ``perception: fused`` evaluates a sensor's error [m]."""
    return np.minimum(true, params.ray_exit + params.r_yellow)


def fused_estimate(true: np.ndarray, at_yellow: np.ndarray, params) -> np.ndarray:
    """``perception: fused``: every ray reads ``true + sum_i w_i mean_rays(error_i)`` [m].

    A ray's error is what the sensor misreads an obstacle by at the decision point: at its
    true distance if that is inside the yellow zone, else at the yellow threshold
    (``at_yellow`` is the estimate of :func:`deliver` at :func:`decision_distance`). So a
    bias reads every beam long by itself, as in the closed-form model's fused error, while
    the flat far end of an infrared table, where a few raw units are decimetres, does not
    leak into every beam. The per-sensor error is the mean over its rays; ``w`` are the spec's
    normalised fusion weights. Sums run ray by ray and sensor by sensor in index order, as in
    the compiled kernel.
    """
    error = at_yellow - decision_distance(true, params)
    fused = np.zeros(true.shape[0])
    for i, (start, count) in enumerate(
        zip(params.sensor_ray_start, params.sensor_ray_count, strict=True)
    ):
        total = np.cumsum(error[:, start : start + count], axis=1)[:, -1]
        fused = fused + params.fused_weights[i] * (total / count)
    return np.minimum(np.maximum(true + fused[:, None], 0.0), params.ray_range)
