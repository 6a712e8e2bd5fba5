"""The report's rare-event block: collision estimates by subset simulation or importance
sampling (docs/rare-events.md).

Read from the assessment's frozen ``rare_event`` tuple (one
:class:`~safetykit.results.rare.MissionRareEvent` per mission) and its simulation: per
mission the estimate with its 95 % CI next to the crude Monte Carlo estimate and its 95 %
upper bound, and a figure of the level-by-level progress (each level's threshold on the
minimum clearance and its running probability ``P(g <= b_j)``).
"""

from __future__ import annotations

from typing import Any

from safetykit.report.text import fmt


def _crude(simulation: Any, mission: int, confidence: float = 0.95) -> dict[str, str]:
    """The crude estimate of ``P(collision per episode)`` and its one-sided upper bound."""
    from safetykit.judge.intervals import clopper_pearson_upper

    if simulation is None or mission >= len(simulation.missions):
        return {"p": "–", "upper": "–", "per_km": "–", "episodes": "–"}
    m = simulation.missions[mission]
    k, n = int(sum(1 for c in m.collisions if c > 0)), int(m.episodes)
    return {
        "p": fmt(k / n, 3),
        "upper": fmt(clopper_pearson_upper(k, n, confidence), 3),
        "per_km": fmt(m.collisions_per_km, 3),
        "episodes": f"{n:,}",
    }


def rare_event(a: Any) -> dict[str, Any] | None:
    """The block's context, or ``None`` when no rare-event estimate ran."""
    results = getattr(a, "rare_event", None)
    if not results:
        return None
    rows = []
    for r in results:
        low, high = r.ci95 if r.converged else (None, None)
        klow, khigh = r.collisions_per_km_ci95 if r.converged else (None, None)
        rows.append({
            "mission": str(r.mission + 1),
            "p": fmt(r.p_collision_per_episode if r.converged else None, 3),
            "ci": f"[{fmt(low, 3)}, {fmt(high, 3)}]",
            "cov": fmt(r.cov if r.converged else None, 2),
            "per_km": fmt(r.collisions_per_km if r.converged else None, 3),
            "per_km_ci": f"[{fmt(klow, 3)}, {fmt(khigh, 3)}]",
            "episodes": f"{r.result.evaluations + r.rerun_evaluations:,}",
            "levels": str(len(r.result.levels)),
            "method": r.result.method.replace("_", " "),
            "converged": "yes" if r.converged else "no (see below)",
            "reason": getattr(r.result, "reason", ""),
            "crude": _crude(a.simulation, r.mission),
        })  # fmt: skip
    stopped = [f"mission {r.mission + 1}: {r.result.reason or 'not converged'}"
               for r in results if not r.converged]  # fmt: skip
    fallbacks = [f"mission {r.mission + 1}: {r.fallback}"
                 for r in results if getattr(r, "fallback", "")]  # fmt: skip
    return {"rows": rows, "figure": rare_figure(results), "stopped": stopped,
            "fallbacks": fallbacks}  # fmt: skip


def rare_figure(results: Any) -> str:
    """Level by level: the threshold ``b_j`` [m of clearance above r_R] and the running
    probability ``P(g <= b_j)``, one line per mission, as an SVG ``data:`` URI."""
    import matplotlib

    from safetykit.report.figures import RC, Figures, finish

    with matplotlib.rc_context(RC):
        fig, (left, right) = Figures.subplots(1, 2, figsize=(7.2, 2.4))
        for r in results:
            levels = [rec.level for rec in r.result.levels]
            label = f"mission {r.mission + 1}"
            left.plot(levels, [rec.threshold for rec in r.result.levels], "o-", label=label)
            right.semilogy(levels, [rec.probability for rec in r.result.levels], "o-",
                           label=label)  # fmt: skip
            right.semilogy(levels, [rec.conditional_probability for rec in r.result.levels],
                           "x:", color=right.lines[-1].get_color(), alpha=0.6)  # fmt: skip
        from matplotlib.ticker import MaxNLocator

        for ax in (left, right):
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        left.axhline(0.0, color="tab:red", lw=0.8)
        left.set_xlabel("level")
        left.set_ylabel("threshold b [m]")
        left.set_title("threshold on min clearance - r_R (0: collision)")
        right.set_xlabel("level")
        right.set_ylabel("probability")
        right.set_title("P(g <= b) (o) and conditional P per level (x)")
        left.legend(fontsize=7)
        fig.tight_layout()
        return finish(fig)
