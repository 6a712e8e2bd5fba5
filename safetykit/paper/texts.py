"""The paper-validation texts: the readings of the paper's ambiguities and the claims' rules.

:mod:`safetykit.paper_grid` builds the experiment grid from these constants; the report and
``paper-validation.md`` print :data:`DECISIONS` under "How the paper's ambiguities are read".
:mod:`safetykit.paper_claims` pairs :data:`CLAIM_TEXTS` with the rules that decide them.
"""

from __future__ import annotations

from dataclasses import dataclass

KHEPERA_BAND = 0.086 - 0.026
"""Khepera III yellow band b_Y [m] (Table I)."""
RAW_IR_UNIT_M = (0.0945 - 0.0855) / (101 - 78)
"""One raw Khepera III infrared unit in metres at the yellow-zone edge (r_Y = 0.086 m): the
slope of the Webots lookup table between 0.0855 m -> 101 and 0.0945 m -> 78 (docs/robots.md),
about 0.39 mm. Reading "raw" of docs/model.md E14."""
SIGMA_READINGS = {"band": 2.0 * KHEPERA_BAND, "metres": 1.0, "raw": RAW_IR_UNIT_M}
"""The paper's Khepera III "sigma = 1" in metres under each reading (E14): ``band`` keeps the
severity of the Pioneer's Exp. II, sigma / b_Y = 1 m / 0.5 m = 2 (reported); ``metres`` is
literal; ``raw`` is one raw infrared unit."""
PERSISTENCE_S = 1.0
"""``sensors[i].error.correlation_time`` [s] of the ``persistent`` reading of Exp. III and IV,
on every sensor that has an error. The Khepera III (0.21 m/s) crosses its 60 mm yellow band
in about 0.3 s, so a 1 s error lasts the whole approach to an obstacle instead of averaging
out over ~9 duty cycles of 32 ms; and with 1 s the simulator's collision counts matched the
model's E[CC] at sigma 0.05 m. Fixed before the run."""


@dataclass(frozen=True)
class Decision:
    """How one ambiguity of the paper is read: the readings run and the one reported."""

    topic: str
    readings: tuple[str, ...]
    reported: str
    why: str


DECISIONS = (
    Decision(
        "arena (docs/model.md E12)",
        ("5x5 (25 m^2)", "25x25 (25 m x 25 m)"),
        "5x5 for Khepera III, 25x25 for the Pioneers",
        "At 25 m^2 every Pioneer setup is outside the model's domain (1 - pi mu_O R^2 < 0) and "
        "its missions do not fit the arena; at 25 m x 25 m the Khepera III meets almost no "
        "obstacle. The other reading is run side by side; Pioneer points at 5x5 are listed as "
        "outside the model's domain and not simulated.",
    ),
    Decision(
        "obstacle radius of a box (Exp. I)",
        ("half-side s/2", "half-diagonal s/sqrt(2)"),
        "half-side s/2",
        "safetykit's spec convention (docs/model.md mu_R). The circumscribed radius is the other "
        "reading; it changes only the model (the simulated boxes are the same), so both model "
        "readings are compared with one simulation.",
    ),
    Decision(
        "units of the Khepera III sigma = 1 (docs/model.md E14; Exp. III, IV)",
        tuple(f"{k} ({v:.3g} m)" for k, v in SIGMA_READINGS.items()),
        f"band (sigma = 2 b_Y = {SIGMA_READINGS['band']:.3g} m)",
        "Chosen before any run, on physical grounds: 1 m literally is twice the 0.5 m sensor "
        "range (readings saturate at 0 or the range), one raw infrared unit is 0.39 mm (far "
        "below the 60 mm yellow band, no effect possible); 2 b_Y gives the Khepera the "
        "severity sigma / b_Y = 2 of the Pioneer's Exp. II. All three are run.",
    ),
    Decision(
        "correlated injection (docs/model.md E11; Exp. IV)",
        ("scaling: e_j = C[p, j] eps", "cholesky: sigma_j = C[p, j] sigma, E_c = L E"),
        "scaling",
        "The paper's own worked description (ds1 gets 0.8 eps, ds2 0.6 eps, ...) is exactly "
        "safetykit's scaling injection with only the primary sensor noisy. The Cholesky "
        "reading gives sensor j the marginal sigma C[p, j] sigma and correlates the errors "
        "through L; it is run side by side.",
    ),
    Decision(
        "persistence of a faulty sensor's error (Exp. III, IV)",
        (
            "white: drawn afresh every 32 ms duty cycle",
            f"persistent: correlation_time {PERSISTENCE_S:g} s (AR(1), same N(bias, sigma^2))",
        ),
        "white (the verdicts of claims 5 and 6 stay reproducible)",
        "The paper does not say how long an error lasts. White errors average out: Algorithm "
        "1 turns red if any reading is below r_R, so a white error mostly raises false alarms "
        "that the next cycles clear, and the faulty sensor's cost is about false alarms, not "
        "missed detections. A dirty or misaligned sensor reads wrong for seconds. The "
        f"persistent reading puts correlation_time {PERSISTENCE_S:g} s on every sensor that "
        "has an error (with correlated errors, every sensor the primary drives): the "
        "Khepera III crosses its yellow band in about 0.3 s at 0.21 m/s, so the error lasts "
        "the whole approach, and 1 s matched the model's E[CC] in the simulator at sigma "
        "0.05 m. Run side by side at 5x5, sigma = 2 b_Y, both injections; claims 5 and 6 "
        "state what it gives.",
    ),  # fmt: skip
    Decision(
        "path lengths (Exp. I, II)",
        ("Khepera III 2, 3, 4, 5 m", "Pioneers 5, 10, 15, 20 m"),
        "as listed; Fig. 4b, 6 and 7 at the specs' first missions (3 m Khepera, 10 m Pioneer)",
        "The paper gives no lengths. A straight 5 m path is about the longest that fits the "
        "Khepera's 5 m x 5 m arena kept clear of the walls.",
    ),
)


# ----------------------------------------------------------------------------- claims
TREND_RHO = 0.8
"""Claim 3: a model series follows the simulator's when their Spearman rho is at least this."""
RANKING_RHO = 0.6
"""Claim 6: correlated errors rank the sensors like independent ones at this Spearman rho."""
CLAIM_TEXTS = (
    # (number, claim, where in the paper, the verdict rule), in paper_claims' order
    (1, "The model underestimates the traversal time, less so on longer paths.",
     "Sec. IV-C.1, Fig. 4a",
     "holds: the model is below the simulator's 95 % CI at every point and |error| shrinks "
     "with d (Spearman < 0, longest < shortest) for every robot; partly: at least half below "
     "or shrinking for one robot"),
    (2, "The traversal time grows with the obstacle size.", "Sec. IV-C.1, Fig. 4b",
     "holds: the per-size mean time (over the counts) increases with the box side in both the "
     "simulator and the model; partly: in one of them"),
    (3, "Under single-sensor errors E[T] and E[CC] follow the simulator's trend.",
     "Sec. IV-C.2, Fig. 5, 6",
     f"holds: Spearman rho(model, simulator) >= {TREND_RHO} for E[T] and E[CC] in Fig. 5 "
     "(over d) and Fig. 6 (over sigma); partly: for some of the four"),
    (4, "E[CC] matches the simulated collision count after rounding.", "Sec. IV-C.2, Fig. 5b",
     "holds: round(model) = round(simulator) at every Fig. 5 and 6 point; partly: at least "
     "half"),
    (5, "A faulty ds3 or ds4 (front, highest weights) costs the most extra time.",
     "Sec. IV-C.3, Fig. 7c",
     "holds: the two largest simulated extra times are ds3 and ds4 and their CIs lie above "
     "the third's; partly: one of them, or both without separation (simulator only)"),
    (6, "Correlated errors behave like independent ones, ds3 the most influential.",
     "Sec. IV-C.4, Fig. 7a, b",
     f"holds (scaling injection): ds3 has the largest extra time, separated from the "
     f"runner-up, and rho(correlated, independent extra times) >= {RANKING_RHO}; partly: "
     "one of the two (simulator only)"),
)  # fmt: skip
