"""Render the safety case: jinja2 HTML from the report context, then weasyprint PDF.

Safe by construction: the jinja2 environment autoescapes and uses ``StrictUndefined``; spec
strings only ever enter as data, never as template source, and with their invisible
characters made visible (:func:`safetykit.report.text.literal`). weasyprint gets ``base_url`` =
the templates folder and a URL fetcher that serves only ``data:`` URIs and files inside that
folder, and refuses everything else (``file://`` elsewhere, ``http(s)://``, ...). Every
failure of a template or of the renderer is raised as :class:`~safetykit.errors.ReportError`
before any byte is returned, so the caller writes nothing.
"""

from __future__ import annotations

import logging
import mimetypes
from pathlib import Path
from typing import Any
from urllib.parse import unquote, urlsplit

from safetykit.errors import ReportError
from safetykit.report.comparison import compare_context
from safetykit.report.context import build_context
from safetykit.report.figures import draw_figures
from safetykit.report.fleet import build_fleet_context
from safetykit.report.text import FIGURE_LABEL_MAX, literal_copy

log = logging.getLogger(__name__)

REPORT_TEMPLATE = "safety_case.html.j2"
FLEET_TEMPLATE = "fleet.html.j2"
COMPARE_TEMPLATE = "compare.html.j2"


class RefusedURL(ValueError):
    """A resource the report may not load: not ``data:`` and not inside the templates folder."""


def templates_dir() -> Path:
    """The templates folder: inside an installed wheel, else the source checkout's."""
    here = Path(__file__).resolve().parent.parent
    for candidate in (here / "templates", here.parent / "templates"):
        if candidate.is_dir():
            return candidate
    return here / "templates"


def allowed_path(url: str, root: Path) -> Path | None:
    """The local file a ``file:`` URL names if it lies inside ``root``, else ``None``.

    ``data:`` URIs are not files and give ``None`` as well; see :func:`check_url`.
    """
    parts = urlsplit(url)
    if parts.scheme.lower() != "file" or parts.netloc not in ("", "localhost"):
        return None
    path = Path(unquote(parts.path)).resolve()
    return path if path.is_relative_to(root.resolve()) and path.is_file() else None


def check_url(url: str, root: Path) -> None:
    """Raise :class:`RefusedURL` unless ``url`` is ``data:`` or a file inside ``root``."""
    if url.lower().startswith("data:") or allowed_path(url, root) is not None:
        return
    raise RefusedURL(f"the report may load only data: URIs and its own templates, not {url!r}")


def make_url_fetcher(root: Path | None = None):
    """A weasyprint URL fetcher confined to ``data:`` URIs and the files inside ``root``."""
    from weasyprint.urls import URLFetcher, URLFetcherResponse

    folder = (root or templates_dir()).resolve()

    class ConfinedFetcher(URLFetcher):
        def fetch(self, url, headers=None):
            check_url(url, folder)
            if url.lower().startswith("data:"):
                return super().fetch(url, headers)
            path = allowed_path(url, folder)
            kind = mimetypes.guess_type(path.name)[0] or "application/octet-stream"
            return URLFetcherResponse(url, path.read_bytes(), {"Content-Type": kind})

    return ConfinedFetcher(allowed_protocols=("data", "file"), allow_redirects=False)


def _environment(folder: Path):
    import jinja2

    if not folder.is_dir():
        raise ReportError(f"{folder}: the report templates folder does not exist")
    return jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(folder)),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        trim_blocks=True,
        lstrip_blocks=True,
        keep_trailing_newline=True,
    )


def render_template(template: str, folder: Path, context: dict[str, Any]) -> str:
    """One template of ``folder`` rendered with ``context``; its failures as ReportError."""
    import jinja2

    try:
        return _environment(folder).get_template(template).render(**context)
    except jinja2.TemplateSyntaxError as exc:
        where = f"{exc.filename or exc.name}:{exc.lineno}"
        raise ReportError(f"{where}: report template error: {exc.message}") from exc
    except jinja2.TemplateNotFound as exc:
        raise ReportError(f"{folder}: report template {exc.name!r} not found") from exc
    except (jinja2.TemplateError, OSError) as exc:
        raise ReportError(f"{folder / template}: cannot render the report: {exc}") from exc


def render_html(assessment: Any, templates: Path | None = None) -> str:
    """The full HTML of the safety-case report of one Assessment (self-contained).

    Parameters
    ----------
    assessment
        A frozen :class:`safetykit.results.Assessment`; the report reads it and nothing else.
    templates
        The templates folder (default :func:`templates_dir`; tests pass a broken one).

    Raises
    ------
    ReportError
        A template is missing or broken, or a figure cannot be drawn.
    """
    folder = templates or templates_dir()
    try:
        context = build_context(assessment)
        # The figures read names from the Assessment: literal ones, cut to fit a plot.
        shown = literal_copy(assessment, FIGURE_LABEL_MAX)
        context["figure_uris"] = draw_figures(shown, context["figures"], context["argument"])
    except ReportError:
        raise
    except Exception as exc:  # a figure or context bug: still the report's failure
        raise ReportError(f"cannot build the report: {type(exc).__name__}: {exc}") from exc
    return render_template(REPORT_TEMPLATE, folder, context)


def render_pdf(html: str, templates: Path | None = None) -> bytes:
    """The PDF of a rendered report's HTML, as bytes (the caller writes them atomically).

    Raises
    ------
    ReportError
        weasyprint failed, or produced no PDF.
    """
    folder = (templates or templates_dir()).resolve()
    try:
        from weasyprint import HTML

        document = HTML(
            string=html, base_url=folder.as_uri() + "/", url_fetcher=make_url_fetcher(folder)
        )
        pdf = document.write_pdf()
    except Exception as exc:
        raise ReportError(f"cannot render the PDF: {type(exc).__name__}: {exc}") from exc
    if not pdf or not pdf.startswith(b"%PDF"):
        raise ReportError("cannot render the PDF: the renderer returned no document")
    return pdf


def render_fleet_html(assessments: list[Any], templates: Path | None = None) -> str:
    """The one-page fleet comparison of several assessments, as HTML."""
    try:
        context = build_fleet_context(list(assessments))
    except Exception as exc:
        raise ReportError(f"cannot build the fleet report: {type(exc).__name__}: {exc}") from exc
    return render_template(FLEET_TEMPLATE, templates or templates_dir(), context)


def render_fleet_pdf(assessments: list[Any], templates: Path | None = None) -> bytes:
    """The one-page fleet comparison of several assessments, as PDF bytes."""
    return render_pdf(render_fleet_html(assessments, templates), templates)


def render_compare_html(comparison: Any, templates: Path | None = None) -> str:
    """The comparison of design options (a :class:`safetykit.compare.Comparison`), as HTML."""
    try:
        context = compare_context(comparison)
    except Exception as exc:
        raise ReportError(f"cannot build the comparison: {type(exc).__name__}: {exc}") from exc
    return render_template(COMPARE_TEMPLATE, templates or templates_dir(), context)


def render_compare_pdf(comparison: Any, templates: Path | None = None) -> bytes:
    """The comparison of design options, as PDF bytes (``compare.pdf``)."""
    return render_pdf(render_compare_html(comparison, templates), templates)
