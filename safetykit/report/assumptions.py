"""The model's assumptions A1-A6 checked against the spec and the run's own evidence.

Each assumption (:data:`safetykit.report.text.ASSUMPTIONS`, docs/model.md) gets a status and
the way it was reached (docs/model.md, "Checking the assumptions"):

- ``checked``: the spec or the run's evidence shows it holds (what was compared is named);
- ``violated``: the spec or the evidence shows it does not hold for this robot; the rows that
  rest on it (the model's) are then weaker than they look, and the text says which evidence
  does not rest on it;
- ``assumed``: nothing in the run can test it; the safety case takes it on trust.

What the simulator shows is checked *in the simulator*: no assumption about the real robot
or site is ever marked checked by the simulator alone (A6 says so).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Literal

from safetykit.model.equations import R_OVER_D_WARNING
from safetykit.report.text import ASSUMPTIONS

Check = Literal["checked", "violated", "assumed"]


@dataclass(frozen=True)
class AssumptionCheck:
    """One assumption, its status for this run and how that status was reached."""

    id: str
    statement: str
    status: Check
    how: str


def _plural(n: int, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


def _a1(a: Any) -> tuple[Check, str]:
    reasons = []
    if movers := a.spec.environment.moving_obstacles:
        count = sum(m.count for m in movers)
        kinds = ", ".join(sorted({m.kind for m in movers}))
        reasons.append(
            f"the spec has {_plural(count, 'moving obstacle')} ({kinds}): the model treats every "
            "obstacle as static, the simulator moves them, so for them only the simulator's "
            "rows are evidence"
        )
    if a.spec.site is not None:
        reasons.append(
            "the site map's fixed structure (walls, racks) is not a Poisson field: the model "
            "counts only the random obstacles, the simulator drives the map as drawn"
        )
    if reasons:
        return "violated", "; ".join(reasons)
    return (
        "checked",
        "the simulator draws the obstacles from this process (static, unknown, Poisson or "
        "gamma-clustered); that the real floor looks like it is assumed",
    )


def _a2(a: Any) -> tuple[Check, str]:
    spec = a.spec
    reasons = []
    persistent = [s.name for s in spec.sensors if s.error.correlation_time > 0]
    if persistent:
        reasons.append(f"errors persist over time (correlation_time > 0): {', '.join(persistent)}")
    ranged = [s.name for s in spec.sensors if s.response.kind != "range"]
    if ranged:
        reasons.append(f"noise depends on the range (response not `range`): {', '.join(ranged)}")
    if spec.controller.perception == "nearest":
        reasons.append(
            "the controller reacts to the nearest reading, not to the weighted fused error"
        )
    if not reasons:
        return "checked", "the spec's error models are white Gaussian and the controller fuses"
    return "violated", "; ".join(reasons)


def _rows(a: Any) -> list[Any]:
    """The validation rows of ``a`` (none without a simulation)."""
    return [] if a.validation is None else list(a.validation.rows)


def _validation_rows(a: Any, metric: str) -> list[Any]:
    return [v for v in _rows(a) if v.metric == metric]


def _a3(a: Any) -> tuple[Check, str]:
    rows = _validation_rows(a, "collisions")
    if not rows:
        return "assumed", "the simulator did not run: no red-zone entries to compare with E[CC]"
    agree = [v.mission for v in rows if v.agree]
    if len(agree) == len(rows):
        return (
            "checked",
            f"in the simulator: E[CC] agrees with the red-zone entries on {len(rows)} of "
            f"{len(rows)} missions (validation)",
        )
    off = ", ".join(str(v.mission) for v in rows if not v.agree)
    return (
        "violated",
        f"E[CC] disagrees with the simulator's red-zone entries on mission(s) {off} "
        f"({len(agree)} of {len(rows)} agree; validation)",
    )


def _a4(a: Any) -> tuple[Check, str]:
    ratios = [m.domain.get("R_over_d") for m in a.model.missions]
    known = [(i, r) for i, r in enumerate(ratios) if r is not None]
    if not known:
        return "assumed", "R / d was not computed"
    shown = ", ".join(f"mission {i}: {r:.3g}" for i, r in known)
    high = [i for i, r in known if r > R_OVER_D_WARNING]
    if high:
        return (
            "violated",
            f"R / d above {R_OVER_D_WARNING:g} ({shown}): E[T] is underestimated (erratum E4)",
        )
    return "checked", f"R / d at most {R_OVER_D_WARNING:g} ({shown})"


def _a5(a: Any) -> tuple[Check, str]:
    missions = a.model.missions
    bad = [i for i, m in enumerate(missions) if not m.valid]
    worst = max((m.domain.get("p_encounter", 0.0) for m in missions), default=0.0)
    if bad:
        return (
            "violated",
            f"mission(s) {', '.join(map(str, bad))} lie outside the validity domain: their "
            "model rows are not evaluated",
        )
    return (
        "checked",
        f"every mission inside the domain (1 - pi mu_O R^2 > 0, D > 0; largest p = {worst:.3g} "
        "<= 1)",
    )


def _a6(a: Any) -> tuple[Check, str]:
    rows = _rows(a)
    if not rows:
        return "assumed", "no simulation ran: nothing corroborates or contradicts the model"
    agree = sum(v.agree for v in rows)
    return (
        "assumed",
        f"the model and the simulator agree on {agree} of {len(rows)} validation rows; that "
        "corroborates the model against the simulator, not the simulator against the robot: "
        "no measurement of the real robot is part of this assessment",
    )


CHECKS = {"A1": _a1, "A2": _a2, "A3": _a3, "A4": _a4, "A5": _a5, "A6": _a6}


def check_assumptions(a: Any) -> tuple[AssumptionCheck, ...]:
    """A1-A6 of :data:`~safetykit.report.text.ASSUMPTIONS`, each with its status for the
    assessment ``a`` (an :class:`~safetykit.results.Assessment`) and how it was reached."""
    out = []
    for key, statement in ASSUMPTIONS.items():
        status, how = CHECKS[key](a)
        out.append(AssumptionCheck(key, statement, status, how))
    return tuple(out)


def summary(checks: tuple[AssumptionCheck, ...]) -> str:
    """``"2 checked, 3 violated, 1 assumed"``, in that order, zero counts left out."""
    counts = {s: sum(c.status == s for c in checks) for s in ("checked", "violated", "assumed")}
    return ", ".join(f"{n} {s}" for s, n in counts.items() if n)
