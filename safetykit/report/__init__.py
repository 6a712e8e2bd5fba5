"""The safety-case report: HTML from the frozen Assessment, PDF through weasyprint.

>>> from safetykit.report import render_html, render_pdf   # doctest: +SKIP
>>> pdf = render_pdf(render_html(assessment))               # doctest: +SKIP

The report reads the Assessment and nothing else; it never recomputes a result. jinja2,
matplotlib and weasyprint are imported only when a report is rendered. The paper study draws
its figures with the report's setup (:data:`RC`, :class:`Figures`, :func:`finish`) and renders
its own template with :func:`render_template`.
"""

from __future__ import annotations

from safetykit.report.figures import RC, Figures, finish
from safetykit.report.render import (
    check_url,
    make_url_fetcher,
    render_compare_html,
    render_compare_pdf,
    render_fleet_html,
    render_fleet_pdf,
    render_html,
    render_pdf,
    render_template,
    templates_dir,
)

__all__ = [
    "RC",
    "Figures",
    "check_url",
    "finish",
    "make_url_fetcher",
    "render_compare_html",
    "render_compare_pdf",
    "render_fleet_html",
    "render_fleet_pdf",
    "render_html",
    "render_pdf",
    "render_template",
    "templates_dir",
]
