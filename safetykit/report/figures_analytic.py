"""The figures of the analytic section: the fused-sigma curves and the model margins."""

from __future__ import annotations

import math
from typing import Any

from safetykit.report.figures_canvas import Figures, _safe, finish

CENTRED = {"ha": "center", "va": "center"}
SIM_STYLE = {"fmt": "o", "ms": 4, "color": "tab:red", "capsize": 3}


def _nan(values) -> list[float]:
    return [math.nan if v is None else float(v) for v in values]


def curves_figure(sweep: Any) -> str:
    """E[T] and E[CC] against the fused sigma: model curves, simulator means with 95 % CIs."""
    fig, axes = Figures.subplots(1, 2, figsize=(7.2, 3.1))
    grid = list(sweep.fused_sigma_m)
    panels = (
        ("expected_time_s", "sim_time_mean_s", "sim_time_ci95", "E[T] [s]"),
        ("expected_collisions", "sim_collisions_mean", "sim_collisions_ci95", "E[CC] [-]"),
    )
    for ax, (model_key, sim_key, ci_key, label) in zip(axes, panels, strict=True):
        # One mission (the simulated one): other missions' E[T] would only rescale the axis.
        index = sweep.sim_mission or 0
        mission = sweep.missions[index]
        model = getattr(mission, model_key)
        legend = f"model ({sweep.variant}), mission {index} ({mission.length_m:g} m)"
        ax.plot(grid, _nan(model), lw=1.8, color="tab:blue", label=legend)
        if all(v is None for v in model):
            ax.text(0.5, 0.5, "outside the model's\nvalidity domain", **CENTRED, color="#c62828",
                    transform=ax.transAxes)  # fmt: skip
        means, cis = getattr(mission, sim_key), getattr(mission, ci_key)
        if means is not None:  # a point where no episode succeeded has no mean time
            shown = [j for j, m in enumerate(means) if m is not None and cis[j] is not None]
            low = [means[j] - cis[j][0] for j in shown]
            high = [cis[j][1] - means[j] for j in shown]
            xs, ys = [sweep.sim_fused_sigma_m[j] for j in shown], [means[j] for j in shown]
            ax.errorbar(xs, ys, yerr=[low, high], **SIM_STYLE, label="simulator mean, 95 % CI")
        ax.axvline(sweep.yellow_band_m, color="#d4a600", ls="--", lw=1, label="yellow band b_Y")
        ax.axvline(sweep.spec_fused_sigma_m, color="k", ls=":", lw=1, label="this spec")
        ax.set_xlabel("fused sigma [m]")
        ax.set_ylabel(label)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=4, fontsize=7, frameon=False)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    return finish(fig)


def margins_figure(margins: Any) -> str:
    """Per sensor, the model margin of sigma and of bias against the nominal (docs/margins.md).

    A bar is the margin; a margin beyond the searched range is a hatched bar to that range
    marked ">"; the black tick is the sensor's nominal value.
    """
    names = [_safe(m.sensor) for m in margins.model]
    n = len(names)
    fig, axes = Figures.subplots(1, 2, figsize=(7.2, 0.9 + 0.28 * n), sharey=True)
    panels = (("sigma_max_m", "sigma_nominal_m", "sigma"), ("bias_max_m", "bias_nominal_m", "bias"))
    for ax, (key, nominal_key, label) in zip(axes, panels, strict=True):
        for y, m in enumerate(margins.model):
            value = getattr(m, key)
            if value is None and margins.criteria:
                ax.barh(y, m.searched_to_m, color="none", edgecolor="tab:green", hatch="//", lw=0.8)
                ax.text(m.searched_to_m, y, " >", va="center", fontsize=7, color="tab:green")
            elif value is not None:
                ax.barh(y, value, color="tab:blue", alpha=0.8)
            ax.plot([getattr(m, nominal_key)] * 2, [y - 0.4, y + 0.4], color="k", lw=1.5)
        ax.set_yticks(range(n), names, fontsize=7)
        ax.set_xlabel(f"{label} [m]")
        ax.set_title(f"largest {label} at which every model criterion passes")
        ax.set_xlim(left=0)
    axes[0].invert_yaxis()  # shared: once for both panels, the first sensor on top
    fig.tight_layout()
    return finish(fig)
