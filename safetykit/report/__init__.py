"""The safety-case report: HTML from the frozen Assessment, PDF through weasyprint.

>>> from safetykit.report import render_html, render_pdf   # doctest: +SKIP
>>> pdf = render_pdf(render_html(assessment))               # doctest: +SKIP

The report reads the Assessment and nothing else; it never recomputes a result. jinja2,
matplotlib and weasyprint are imported only when a report is rendered.
"""

from __future__ import annotations

from safetykit.report.render import (
    check_url,
    make_url_fetcher,
    render_compare_html,
    render_compare_pdf,
    render_fleet_html,
    render_fleet_pdf,
    render_html,
    render_pdf,
    templates_dir,
)

__all__ = [
    "check_url",
    "make_url_fetcher",
    "render_compare_html",
    "render_compare_pdf",
    "render_fleet_html",
    "render_fleet_pdf",
    "render_html",
    "render_pdf",
    "templates_dir",
]
