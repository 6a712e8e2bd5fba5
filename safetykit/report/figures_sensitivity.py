"""The figures of the sensitivity section: Sobol indices and Morris screening."""

from __future__ import annotations

import math
from typing import Any

from safetykit.report.figures_canvas import Figures, _safe, finish


def _panels(count: int, height_each: float, width: float = 7.2, sharey: bool = False):
    columns = min(3, count)
    rows = math.ceil(count / columns)
    fig, axes = Figures.subplots(
        rows, columns, figsize=(width, height_each * rows), squeeze=False, sharey=sharey
    )
    for ax in axes.flat[count:]:
        ax.set_visible(False)
    return fig, list(axes.flat[:count])


def _none0(value) -> float:
    return 0.0 if value is None else float(value)


def sobol_figure(sens: Any) -> str:
    """Horizontal S1 / ST bars with their bootstrap CI whiskers, one panel per output."""
    from safetykit.report.sensitivity_section import output_label, sobol_results

    # The model's own analysis and the simulator's; the like-for-like model run is tabled.
    panels = [
        (label, result, name)
        for label, result in sobol_results(sens)
        if result is not sens.model_like_sim
        for name, out in result.outputs.items()
        if out.informative
    ][:6]
    factors = max((len(r.factors) for _, r, _ in panels), default=1)
    same = len({r.factors for _, r, _ in panels}) <= 1  # one factor list: label it once
    fig, axes = _panels(max(1, len(panels)), 0.9 + 0.2 * factors, sharey=same)
    for ax, (label, result, name) in zip(axes, panels, strict=False):
        out = result.outputs[name]
        ys = list(range(len(result.factors)))
        s1 = [_none0(out.indices[f].S1) for f in result.factors]
        st = [_none0(out.indices[f].ST) for f in result.factors]
        s1e = [_none0(out.indices[f].S1_conf) for f in result.factors]
        ste = [_none0(out.indices[f].ST_conf) for f in result.factors]
        ax.barh(
            [y - 0.2 for y in ys],
            s1,
            0.4,
            xerr=s1e,
            color="tab:blue",
            label="S1",
            error_kw={"lw": 0.8, "capsize": 2},
        )
        ax.barh(
            [y + 0.2 for y in ys],
            st,
            0.4,
            xerr=ste,
            color="tab:orange",
            label="ST",
            error_kw={"lw": 0.8, "capsize": 2},
        )
        ax.set_yticks(ys, [_safe(f) for f in result.factors], fontsize=6.5)
        if not same or ax is axes[0]:
            ax.invert_yaxis()
        ax.set_xlim(min(0.0, min(s1) - 0.05), 1.05)
        ax.set_title(_safe(f"{output_label(name)} ({label})"), fontsize=7.5)
        ax.set_xlabel("index [-]")
    if panels:
        axes[0].legend(fontsize=6.5, loc="lower right")
    fig.tight_layout()
    return finish(fig)


def morris_figure(sens: Any) -> str:
    """Morris mu* against sigma, one panel per output, the leading factors labelled."""
    from safetykit.report.sensitivity_section import morris_results, output_label

    panels = [
        (label, result, name)
        for label, result in morris_results(sens)
        for name in result.outputs
        if result.informative.get(name, True)
    ][:6]
    fig, axes = _panels(max(1, len(panels)), 2.4)
    for ax, (label, result, name) in zip(axes, panels, strict=False):
        stats = result.outputs[name]
        mu = [_none0(stats[f].mu_star) for f in result.factors]
        sigma = [_none0(stats[f].sigma) for f in result.factors]
        ax.scatter(mu, sigma, s=14, color="tab:purple", zorder=3)
        top = sorted(range(len(mu)), key=lambda i: -mu[i])[:3]
        for i in top:
            ax.annotate(
                _safe(result.factors[i]),
                (mu[i], sigma[i]),
                fontsize=6,
                xytext=(3, 3),
                textcoords="offset points",
            )
        peak = max(mu + sigma + [1e-12])
        ax.plot([0, peak], [0, peak], color="0.6", lw=0.8, ls="--", label="sigma = mu*")
        ax.set_title(_safe(f"{output_label(name)} ({label})"), fontsize=7.5)
        ax.set_xlabel("mu*")
        ax.set_ylabel("sigma")
    if panels:
        axes[0].legend(fontsize=6.5, loc="upper left")
    fig.tight_layout()
    return finish(fig)
