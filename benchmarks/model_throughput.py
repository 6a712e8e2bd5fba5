"""Throughput of the closed-form model: vectorised numpy versus a plain Python loop.

Run ``python benchmarks/model_throughput.py``. The case is Khepera III (docs/model.md worked
numbers: d = 10 m, v = 0.21 m/s, 15 boxes of 0.4 m in 25 m^2, zones 0.026 / 0.086 m), the
``corrected`` variant, the paper's circulant correlation, Cholesky injection and normalised
paper weights. Each evaluation takes one vector of 9 sensor sigmas (as the Sobol analysis
does): fused sigma, then T0, Pr(O_Y), Pr(miss), E[T], E[CC], and optionally the 9 exact local
sensitivities of E[T] and E[CC]. The scalar loop writes the same formulas with the math
module and is timed in the same run. Prints one table.
"""

from __future__ import annotations

import math
import time

import numpy as np

from safetykit import model
from safetykit.model import fusion

KHEPERA_ROW = [1.0, 0.8, 0.6, 0.4, 0.2, 0.2, 0.4, 0.6, 0.8]
KHEPERA_WEIGHTS = [0.016, 0.1, 0.133, 0.233, 0.216, 0.149, 0.1, 0.016, 0.033]
CASE = {
    "d": 10.0,
    "v": 0.21,
    "tau": 0.032,
    "mu_O": 0.6,
    "mu_R": 0.2,
    "r_R": 0.026,
    "r_Y": 0.086,
    "mu_f": 0.0,
}
SIGMA_BOUNDS = (0.0, 0.05)  # m, robots/khepera3.yaml sensitivity.sigma_bounds
BATCHES = (1, 1_000, 100_000, 1_000_000)
MIN_SECONDS = 0.5


def vectorised(sigmas, weights, rho, sensitivities: bool):
    """One vectorised call over ``sigmas`` (m, 9): the way the Sobol analysis calls the model."""
    inputs = model.ModelInputs(sigma_f=fusion.fused_sigma(weights, sigmas, rho, "cholesky"), **CASE)
    out = model.evaluate(inputs, "corrected")
    if not sensitivities:
        return out, None
    return out, model.local_sensitivities(inputs, "corrected", weights, sigmas, rho, "cholesky")


def scalar(sigmas, weights, rho, sensitivities: bool):
    """The same formulas (docs/model.md, corrected, Eq. 3-7) as a plain Python loop, math module."""
    d, v, mu_O, mu_R, r_R, r_Y, mu_f = (
        CASE[k] for k in ("d", "v", "mu_O", "mu_R", "r_R", "r_Y", "mu_f")
    )
    n = len(weights)
    R, b_Y = mu_R + r_Y, r_Y - r_R
    free = 1.0 - math.pi * mu_O * R * R
    results = []
    for s in sigmas:
        u = [weights[i] * s[i] for i in range(n)]
        rho_u = [sum(rho[i][j] * u[j] for j in range(n)) for i in range(n)]
        sigma_f = math.sqrt(max(sum(u[i] * rho_u[i] for i in range(n)), 0.0))
        t0 = (d / v) / free
        p_oy = 1.0 - math.exp(-mu_O * 2.0 * math.pi * mu_R * R)
        if sigma_f > 0:
            z = (b_Y - mu_f) / sigma_f
            p_miss = 0.5 * math.erfc(z / math.sqrt(2.0))
        else:
            z, p_miss = math.inf, 1.0 if mu_f > b_Y else 0.0
        D = 1.0 - math.pi * mu_O * R * (R + b_Y * p_miss)
        e_t = (d / v) / D
        e_cc = 2.0 * d * mu_O * R * p_miss / D
        row = [t0, p_oy, p_miss, e_t, e_cc]
        if sensitivities:
            dt_dpm = (d / v) * math.pi * mu_O * R * b_Y / (D * D)
            dc_dpm = 2.0 * d * mu_O * R * free / (D * D)
            dpm = (
                math.exp(-0.5 * z * z) / math.sqrt(2 * math.pi) * z / sigma_f
                if sigma_f > 0
                else 0.0
            )
            grad = [
                weights[i] * rho_u[i] / sigma_f if sigma_f > 0 else weights[i] for i in range(n)
            ]
            row.append([dt_dpm * dpm * g for g in grad])
            row.append([dc_dpm * dpm * g for g in grad])
        results.append(row)
    return results


def rate(function, sigmas, *args) -> float:
    """Evaluations per second: repeat the call until MIN_SECONDS have passed, best of 3."""
    best = math.inf
    for _ in range(3):
        calls, start = 0, time.perf_counter()
        while True:
            function(sigmas, *args)
            calls += 1
            elapsed = time.perf_counter() - start
            if elapsed >= MIN_SECONDS / 3:
                break
        best = min(best, elapsed / calls)
    return len(sigmas) / best


def main() -> None:
    rng = np.random.default_rng(0)
    weights, _ = fusion.normalised_weights(np.array(KHEPERA_WEIGHTS))
    rho = fusion.correlation_matrix("circulant", KHEPERA_ROW, 9)
    sigmas = rng.uniform(*SIGMA_BOUNDS, (max(BATCHES), 9))
    check = sigmas[:50]
    for sens in (False, True):  # the two implementations agree before they are timed
        out, derivatives = vectorised(check, weights, rho, sens)
        slow = scalar(check.tolist(), weights.tolist(), rho.tolist(), sens)
        np.testing.assert_allclose(out.expected_collisions, [r[4] for r in slow], rtol=1e-10)
        if sens:
            np.testing.assert_allclose(derivatives[0], [r[5] for r in slow], rtol=1e-10)
            np.testing.assert_allclose(derivatives[1], [r[6] for r in slow], rtol=1e-10)
    rows = []
    for sens in (False, True):
        loop = rate(scalar, sigmas[:20_000].tolist(), weights.tolist(), rho.tolist(), sens)
        rows.append(("scalar loop (math)", "-", sens, loop, 1.0))
        for batch in BATCHES:
            fast = rate(vectorised, sigmas[:batch], weights, rho, sens)
            rows.append(("vectorised numpy", f"{batch:,}", sens, fast, fast / loop))
    print(f"Khepera III, corrected, 9 sensors, circulant rho, cholesky; numpy {np.__version__}")
    header = ("implementation", "batch", "sensitivities", "evaluations/s", "x loop")
    print("{:<20} {:>10} {:>14} {:>15} {:>9}".format(*header))
    for name, batch, sens, evals, ratio in rows:
        flag = "included" if sens else "excluded"
        print(f"{name:<20} {batch:>10} {flag:>14} {evals:>15,.0f} {ratio:>9.2f}")


if __name__ == "__main__":
    main()
