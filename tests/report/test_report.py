"""The safety-case report: context (no weasyprint), HTML safety, URL confinement, the PDF.

The PDF is read back with pypdf: what an auditor sees must be what the Assessment holds.
"""

from __future__ import annotations

import dataclasses
import re
import shutil
from io import BytesIO
from types import SimpleNamespace
from typing import Any

import pytest
from conftest import robot_group

from safetykit.errors import ReportError
from safetykit.model.fusion import resolve
from safetykit.pipeline import Options, run
from safetykit.report import check_url, make_url_fetcher, render_html, render_pdf, templates_dir
from safetykit.report.context import build_context, criterion_rows, inconclusive_lines
from safetykit.report.fleet import build_fleet_context, criterion_statement
from safetykit.report.render import RefusedURL, render_fleet_pdf
from safetykit.results import (
    Assessment,
    CriterionResult,
    FactorIndices,
    FaultCampaign,
    FaultEffect,
    LocalSensitivity,
    MorrisIndices,
    MorrisResult,
    OutputIndices,
    SensitivityResult,
    SensorSensitivity,
    SobolResult,
)
from safetykit.sensitivity.ranking import build_rankings
from safetykit.sensitivity.sweep import sigma_sweep
from safetykit.spec import load_spec, parse_spec

pypdf = pytest.importorskip("pypdf")

HOSTILE_NAME = "<b>{{ 7*7 }}</b>"


# ----------------------------------------------------------------------------- helpers
def quick_assessment(spec) -> Assessment:
    return run(spec, Options(simulate=False, sensitivity=False))


def with_sweep(a: Assessment, sweep) -> Assessment:
    """The Assessment with its ``sweep`` field set."""
    return dataclasses.replace(a, sweep=sweep)


def fake_sensitivity(spec) -> SensitivityResult:
    """A small, hand-made SensitivityResult (values invented; the report only shows them)."""
    names = (*spec.sensor_names, "environment.obstacles.count")
    bounds = tuple((0.0, 0.05) for _ in spec.sensor_names) + ((5.0, 25.0),)
    indices = {
        n: FactorIndices(S1=0.05 * (i % 4), S1_conf=0.02, ST=0.06 * (i % 4) + 0.01, ST_conf=0.03)
        for i, n in enumerate(names)
    }
    empty = {n: FactorIndices(None, None, None, None) for n in names}
    sobol = SobolResult(
        target="model",
        samples=256,
        evaluations=256 * (len(names) + 2),
        factors=names,
        bounds=bounds,
        outputs={
            "expected_collisions": OutputIndices("expected_collisions", True, 0.2, indices, True),
            "p_miss": OutputIndices("p_miss", False, 0.0, empty, False, note="output constant"),
        },
        seed=0,
        conf_level=0.95,
        num_resamples=200,
    )
    morris = MorrisResult(
        target="model",
        trajectories=16,
        levels=4,
        factors=names,
        bounds=bounds,
        outputs={
            "expected_collisions": {
                n: MorrisIndices(0.1 * (i % 5), 0.01, 0.05 * (i % 3)) for i, n in enumerate(names)
            }
        },
        informative={"expected_collisions": True},
        seed=0,
    )
    lengths = tuple(m.length_m for m in spec.missions)
    local = LocalSensitivity(
        point="the middle of the sigma bounds",
        sigmas_m=tuple(0.025 for _ in spec.sensor_names),
        lengths_m=lengths,
        missions=tuple(
            {n: SensorSensitivity(0.5 * k, 0.01 * k) for k, n in enumerate(spec.sensor_names)}
            for _ in lengths
        ),
    )
    fault = FaultCampaign(
        kind="single",
        sigma_m=0.05,
        reading="One sensor at sigma 0.05 m, the others perfect.",
        episodes=None,
        seed=None,
        baseline={"model:0": (16.89, 0.0)},
        effects=tuple(
            FaultEffect(n, "model", 0, lengths[0], 0.01 * k, None, 0.002 * k, None)
            for k, n in enumerate(spec.sensor_names)
        ),
    )
    ranking = build_rankings(spec.sensor_names, sobol, FakePaired(spec.sensor_names))
    return SensitivityResult(
        method="sobol",
        target="model",
        samples=256,
        mission=0,
        local=(local,),
        screening=morris,
        global_model=sobol,
        model_like_sim=None,
        simulation=None,
        single_fault=fault,
        correlated_fault=None,
        agreement=(),
        ranking=ranking,
    )


class FakePaired:
    """A stand-in for the simulator's paired campaign: sensor k's share is 0.5 - 0.06 k with
    a +/- 0.02 interval (disjoint intervals: distinct ranks), the reverse of the model's for
    some sensors, so the report shows disagreements (validation findings)."""

    converged = False  # provisional: the report must say so

    def __init__(self, sensors):
        order = sorted(sensors, key=lambda n: (sensors.index(n) % 4, n))  # model's weakest first
        self.shares = {
            n: (0.5 - 0.06 * k, 0.48 - 0.06 * k, 0.52 - 0.06 * k) for k, n in enumerate(order)
        }

    def sensor_shares(self, group):
        return {n: tuple(max(v, 0.0) for v in t) for n, t in self.shares.items()}


def pdf_text(pdf: bytes) -> tuple[str, int]:
    reader = pypdf.PdfReader(BytesIO(pdf))
    text = "\n".join(page.extract_text() for page in reader.pages)
    return re.sub(r"[ \t]+", " ", text), len(reader.pages)


def flat(text: str) -> str:
    return re.sub(r"\s+", " ", text)


# ----------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def khepera(robots) -> Assessment:
    """The session's model-only Khepera III (``quick_assessment`` of it, shared)."""
    return robots.model_only("khepera3")


@pytest.fixture(scope="module")
def full(khepera) -> Any:
    """Khepera III with a (model-only) sweep and a hand-made sensitivity result."""
    spec = khepera.spec
    sweep = sigma_sweep(
        spec, fused=resolve(spec), variant="corrected", seed=0, with_simulation=False, quick=True
    )
    sens = fake_sensitivity(spec)
    a = dataclasses.replace(khepera, sensitivity=sens, ranking=sens.ranking)
    return with_sweep(a, sweep)


@pytest.fixture(scope="module")
def full_pdf(full) -> tuple[str, int, dict]:
    html = render_html(full)
    text, pages = pdf_text(render_pdf(html))
    return text, pages, build_context(full)


@pytest.fixture(scope="module")
def bare_pdf(robots) -> tuple[str, int, str]:
    """The model-only Khepera III's PDF: (text, pages, page 1's text, whitespace made one
    space), with its first simulated row replaced by hand by an undecided row with evidence:
    no collision yet, the bound 4.993/km (200 x 3 m) does not meet 2/km and the opposite
    bound 0 does not violate it; 500 episodes needed (set by hand)."""
    khepera = robots.model_only("khepera3")
    rows = list(khepera.criteria)
    k = next(i for i, c in enumerate(rows) if c.source == "simulation")
    note = "0 collisions in 0.6 km planned"
    rows[k] = dataclasses.replace(
        rows[k], value=0.0, bound=4.993, opposite_bound=0.0, episodes_needed=500, note=note
    )
    a = dataclasses.replace(khepera, criteria=tuple(rows))
    reader = pypdf.PdfReader(BytesIO(render_pdf(render_html(a))))
    text = "\n".join(page.extract_text() for page in reader.pages)
    page_1 = flat(reader.pages[0].extract_text())
    return re.sub(r"[ \t]+", " ", text), len(reader.pages), page_1


# ----------------------------------------------------------------------------- context
def test_context_holds_the_assessment_values_without_weasyprint(khepera):
    ctx = build_context(khepera)
    assert ctx["robot"] == "Khepera III"
    assert ctx["verdict"] == "INCONCLUSIVE"  # simulator criteria not evaluated (--no-sim)
    assert ctx["cover"]["sha256"] == khepera.spec_info.sha256
    assert len(ctx["summary"]["criteria"]) == len(khepera.criteria) == 18
    assert ctx["summary"]["passed"] == sum(c.passed for c in khepera.criteria) == 9
    assert ctx["simulation"] is None and ctx["sensitivity"] is None and ctx["ranking"] is None
    # The sweep's model curve needs no simulator: it is drawn even with --no-sim.
    assert ctx["analytic"]["sweep"]["points"] == 41
    assert ctx["limitations"]["not_run"] == ["the simulation", "the sensitivity analysis"]
    assert list(ctx["figures"]) == ["gsn", "robot", "correlation", "curves", "margins"]
    assert [f["number"] for f in ctx["figures"].values()] == [1, 2, 3, 4, 5]
    time_row = ctx["analytic"]["rows"][0]
    assert time_row["time"] == f"{khepera.model.missions[0].expected_time_s:.4g}" == "16.89"
    assert ctx["appendix"]["spec_text"] == khepera.spec_info.text


def test_context_numbers_figures_in_document_order(full):
    ctx = build_context(full)
    assert list(ctx["figures"]) == [
        "gsn",
        "robot",
        "correlation",
        "curves",
        "margins",
        "sobol",
        "morris",
    ]
    assert [f["label"] for f in ctx["figures"].values()] == [f"Figure {n}" for n in range(1, 8)]
    safety = ctx["ranking"]["safety"]
    assert safety["rows"][0]["critical"] and ctx["summary"]["top_sensors"][0]["rank"] == 1
    assert safety["basis"] == "simulation" and safety["provisional"]
    assert [g["name"] for g in ctx["ranking"]["groups"]] == ["safety", "availability", "efficiency"]
    claims = ctx["argument"]["claims"]
    assert [c["id"] for c in claims] == ["G2", "G3", "G4", "G5"]
    # p_miss is 0 at perfect sensing, but without a simulation no validation corroborates
    # the model, so its rows do not count: no counting row, the claim is inconclusive.
    assert claims[2]["status"] == "inconclusive"
    assert claims[3]["status"] == "not evaluated"  # success rate needs the simulator


def test_criterion_rows_state_limit_and_bound(khepera):
    rows = criterion_rows(khepera)
    first = rows[0]
    assert (first["metric"], first["source"], first["limit"], first["result"]) == (
        "collisions per km",
        "model",
        "≤ 2",
        "pass",
    )
    sim = [r for r in rows if r["source"] == "simulation"]
    assert all(r["result"] == "inconclusive" and r["value"] == "–" for r in sim)
    assert sim[-1]["bound_label"] == "95% lower"


def test_impact_speed_rows_show_metres_per_second_and_their_evidence():
    # An inconclusive impact-speed row (no impact above 0.3 m/s in 20 episodes, 59 needed at
    # p_max 0.05): its label carries the unit, its bound is absent, and page 1 says why.
    row = CriterionResult(
        metric="impact_speed_mps",
        source="simulation",
        kind="max",
        limit=0.3,
        confidence=0.95,
        mission=0,
        length_m=3.0,
        value=0.12,
        bound=None,
        opposite_bound=0.12,
        status="inconclusive",
        passed=False,
        episodes_needed=59,
        exceeding=0,
        exceedance_bound=1 - 0.05 ** (1 / 20),
        p_max=0.05,
    )
    (shown,) = criterion_rows(SimpleNamespace(criteria=[row]))
    assert (shown["metric"], shown["limit"], shown["value"], shown["bound"]) == (
        "impact speed [m/s]",
        "≤ 0.3",
        "0.12",
        "–",
    )
    assert shown["bound_label"] == "largest seen, P(above) ≤ 0.05 at 95%"
    assert shown["episodes_needed"] == "59 episodes needed"
    (line,) = inconclusive_lines(SimpleNamespace(criteria=[row]))
    assert "no impact above 0.3 m/s (largest 0.12 m/s)" in line
    assert "upper bound of its probability per episode, 0.1391, is above p_max 0.05" in line
    assert "about 59 episodes per mission" in line


@pytest.mark.slow
def test_page_1_states_inconclusive_rows_with_the_episodes_needed(bare_pdf):
    # The simulated row made undecided by hand (bare_pdf): bound 4.993/km against 2/km,
    # opposite bound 0, 500 episodes needed (criteria.py).
    page_1 = bare_pdf[2]
    assert "INCONCLUSIVE" in page_1
    assert "95% upper bound 4.993 against ≤ 2" in page_1
    assert "a fresh run (another seed) of about 500 episodes per mission passes it" in page_1
    # The rows the --no-sim run could not evaluate: one sentence with their reason.
    assert "8 rows not evaluated (the simulation was switched off)" in page_1


def test_fleet_context_has_one_row_per_robot(khepera):
    ctx = build_fleet_context([khepera, khepera])
    assert ctx["count"] == 2
    assert ctx["rows"][0]["robot"] == "Khepera III"
    assert ctx["rows"][0]["verdict"] == "INCONCLUSIVE"  # --no-sim: simulator rows undecided
    # Every mission and every criterion row of the robot, not only mission 0.
    assert len(ctx["rows"][0]["missions"]) == len(khepera.spec.missions) == 3
    assert len(ctx["rows"][0]["criteria"]) == len(khepera.criteria) == 18
    assert ctx["rows"][0]["top_sensor"] == "not run"


# ----------------------------------------------------------------------------- PDF content
@pytest.mark.slow
def test_pdf_shows_robot_verdict_hash_and_every_criterion(full_pdf, full):
    text, pages, ctx = full_pdf
    assert "Khepera III" in text and "FAIL" in text
    assert full.spec_info.sha256 in re.sub(r"\s+", "", text)
    assert 6 <= pages <= 40
    assert f"page 1 of {pages}" in text and f"page {pages} of {pages}" in text
    lines = flat(text)
    for r in ctx["summary"]["criteria"]:
        row = f"{r['metric']} {r['source']} {r['mission']} {r['limit']} {r['value']} {r['bound']}"
        assert row in lines, row


@pytest.mark.slow
def test_pdf_shows_the_ranking_and_every_figure_caption(full_pdf, full):
    text, _, ctx = full_pdf
    lines = flat(text)
    for group in full.ranking.groups:  # all three rankings, each sensor's row
        for entry in group.entries:
            assert f"{entry.rank} {entry.sensor} {entry.score:.3g}" in lines
    assert full.ranking.findings  # the fake simulator reverses part of the model's order
    for finding in full.ranking.findings:  # every disagreement is a listed finding
        assert flat(finding.text) in lines
    assert "Provisional" in lines and "(provisional)" in lines
    for figure in ctx["figures"].values():
        assert f"{figure['label']}: {figure['caption']}" in lines
    assert "Sobol indices, model" in lines and "Morris screening, model screening" in lines


@pytest.mark.slow
def test_pdf_without_optional_parts_says_not_run(bare_pdf):
    text, pages, _ = bare_pdf
    lines = flat(text)
    assert 6 <= pages <= 40
    assert "The simulation was not run in this assessment." in lines
    assert "The sensor ranking was not run in this assessment." in lines
    assert "The fused-sigma sweep was not run in this assessment." not in lines
    assert "Figure 1: Safety argument for Khepera III" in lines


@pytest.mark.slow
def test_html_is_deterministic_and_self_contained(khepera):
    html = render_html(khepera)
    assert html == render_html(khepera)
    assert "http://" not in html.replace('xmlns="http://www.w3.org/2000/svg"', "")
    assert 'src="data:image/svg+xml;base64,' in html


# ----------------------------------------------------------------------------- safety
HOSTILE_SENSOR = "$x$<i>&amp;"


def hostile_spec():
    text = load_spec("khepera3").source_text
    text = text.replace("name: Khepera III", f"name: '{HOSTILE_NAME}'", 1)
    text = text.replace("- name: ds0", f"- name: '{HOSTILE_SENSOR}'", 1)
    text = text.replace(
        "description: >-", "description: >-\n  {% raw %} $x$ <script>alert(1)</script>", 1
    )
    return parse_spec(text, "hostile.yaml")


@pytest.mark.slow
def test_markup_and_template_syntax_in_a_spec_come_out_literally():
    a = quick_assessment(hostile_spec())
    assert a.spec.name == HOSTILE_NAME
    html = render_html(a)
    assert HOSTILE_NAME not in html  # never as markup
    assert "&lt;b&gt;{{ 7*7 }}&lt;/b&gt;" in html
    assert "<script>" not in html and "&lt;script&gt;" in html
    text, _ = pdf_text(render_pdf(html))
    assert HOSTILE_NAME in text
    assert "<b>49</b>" not in text and "{% raw %}" in text
    assert flat(text).count(HOSTILE_NAME) >= 3  # cover, page headers, listing
    assert HOSTILE_SENSOR in text  # the sensor table


@pytest.mark.slow
def test_spec_strings_stay_literal_inside_the_figures():
    import base64

    spec = hostile_spec()
    sweep = sigma_sweep(
        spec, fused=resolve(spec), variant="corrected", seed=0, with_simulation=False, quick=True
    )
    html = render_html(with_sweep(quick_assessment(spec), sweep))
    svgs = [
        base64.b64decode(chunk).decode("utf-8")
        for chunk in re.findall(r'src="data:image/svg\+xml;base64,([^"]+)"', html)
    ]
    assert len(svgs) == 5  # GSN, robot, correlation, curves, margins
    robot, heatmap, margins = svgs[1], svgs[2], svgs[4]
    for svg in (robot, heatmap, margins):  # not mathtext, not markup: the name, XML-escaped
        assert "$x$&lt;i&gt;&amp;amp;" in svg and "<i>" not in svg
    assert "&lt;b&gt;{{ 7*7 }}&lt;/b&gt;" in svgs[0]  # the GSN goal names the robot


def test_url_fetcher_refuses_everything_but_data_and_templates(tmp_path):
    root = templates_dir()
    for url in (
        "file:///etc/passwd",
        "http://example.com/x.css",
        "https://127.0.0.1/a.png",
        (root.parent / "pyproject.toml").as_uri(),
        root.as_uri() + "/../pyproject.toml",
    ):
        with pytest.raises(RefusedURL):
            check_url(url, root)
    fetcher = make_url_fetcher(root)
    with pytest.raises(RefusedURL):
        fetcher.fetch("file:///etc/passwd")
    with pytest.raises(RefusedURL):
        fetcher.fetch("http://example.com/")
    assert fetcher.fetch("data:text/plain;base64,aGk=").read() == b"hi"
    css = (root / "report.css").as_uri()
    assert fetcher.fetch(css).read() == (root / "report.css").read_bytes()


def test_pdf_never_loads_a_stylesheet_from_outside_the_templates(tmp_path):
    outside = tmp_path / "leak.css"
    outside.write_text('body::after { content: "LEAKED-STYLE"; }')
    inside = tmp_path / "templates"
    shutil.copytree(templates_dir(), inside)
    (inside / "ok.css").write_text('body::after { content: "LOCAL-STYLE"; }')
    page = '<html><head><link rel="stylesheet" href="{}"></head><body>x</body></html>'
    text, _ = pdf_text(render_pdf(page.format(outside.as_uri()), inside))
    assert "LEAKED-STYLE" not in text
    text, _ = pdf_text(render_pdf(page.format("ok.css"), inside))
    assert "LOCAL-STYLE" in text  # the control: the same stylesheet inside is loaded


@pytest.mark.parametrize(
    "broken",
    ["{% if %}", "{{ no_such_variable }}", "{% include 'missing.html.j2' %}"],
)
@pytest.mark.slow
def test_a_broken_template_raises_report_error(tmp_path, khepera, broken):
    folder = tmp_path / "templates"
    shutil.copytree(templates_dir(), folder)
    (folder / "safety_case.html.j2").write_text(broken)
    with pytest.raises(ReportError):
        render_html(khepera, folder)


@pytest.mark.slow
def test_a_missing_templates_folder_raises_report_error(tmp_path, khepera):
    with pytest.raises(ReportError, match="does not exist"):
        render_html(khepera, tmp_path / "nowhere")


@pytest.mark.slow
def test_fleet_pdf_states_every_criterion_of_every_mission_in_full(khepera, robots):
    other = robots.model_only("pioneer3dx")
    text, pages = pdf_text(render_fleet_pdf([khepera, other]))
    lines = flat(text)
    assert "Khepera III" in lines and "Pioneer 3-DX" in lines and "Fleet comparison" in lines
    assert "INCONCLUSIVE 9 0 9" in lines  # verdict, rows passed, failed, inconclusive
    # Every criterion row, stated in full (metric, limit, confidence), with its mission:
    # none is cut at the page edge, and every mission is covered, not only mission 0.
    for a in (khepera, other):
        for c in a.criteria:
            assert f"{criterion_statement(c)} {c.source} {c.mission} ({c.length_m:g} m)" in lines
    assert "success rate ≥ 0.95 at 95% confidence simulation 2 (7.6 m)" in lines


# ----------------------------------------------------------------------------- full pipeline
@pytest.mark.slow
@robot_group("khepera3")
def test_simulated_report_shows_every_section(robots):
    # The session's small but complete Khepera III run (conftest.QUICK): simulator,
    # sensitivity, sweep with simulation; its PDF is the one tests/test_robots.py reads.
    simulated = robots.quick("khepera3")
    ctx = build_context(simulated)
    assert list(ctx["figures"]) == [
        "gsn",
        "robot",
        "correlation",
        "curves",
        "margins",
        "arena",
        "times",
        "sobol",
        "morris",
    ]
    text, pages = robots.quick_pdf("khepera3")
    lines = flat(text)
    assert 6 <= pages <= 40
    assert "not run in this assessment" not in lines
    for figure in ctx["figures"].values():
        assert f"{figure['label']}: {figure['caption']}" in lines
    sim = simulated.simulation
    for i, (row, mission) in enumerate(zip(ctx["simulation"]["rows"], sim.missions, strict=True)):
        assert row["mission"] == f"{i} ({mission.length_m:g} m)"
        assert f"{row['mission']} {row['success']} {mission.timeouts} {row['time']}" in lines
    for entry in simulated.ranking.headline:
        assert f"{entry.rank} {entry.sensor}" in lines
    # The ranking is conditional on the declared severity range (each sensor's faults or its
    # kind's envelope, never one global ceiling), and the summary says so.
    assert "declared fault modes, or its kind's envelope for a sensor without them" in lines
    for r in ctx["summary"]["criteria"]:
        row = f"{r['metric']} {r['source']} {r['mission']} {r['limit']} {r['value']} {r['bound']}"
        assert row in lines, row
    sweep_points = ctx["analytic"]["sweep"]["sim_points"]
    assert len(sweep_points) == 5 and sweep_points[0]["sigma"] == "0"


@pytest.mark.slow
def test_no_criteria_and_outside_the_domain_still_render():
    spec = load_spec("khepera3").with_values(
        {"acceptance": [], "environment.obstacles.count": 120}  # 1 - pi mu_O R^2 < 0
    )
    a = quick_assessment(spec)
    assert a.verdict == "none" and not a.model.missions[0].valid
    sweep = sigma_sweep(
        spec, fused=resolve(spec), variant="corrected", seed=0, with_simulation=False, quick=True
    )
    ctx = build_context(with_sweep(a, sweep))
    assert ctx["verdict"] == "NO CRITERIA" and ctx["argument"]["no_criteria"]
    assert ctx["analytic"]["rows"][0]["time"] == "–"
    text, pages = pdf_text(render_pdf(render_html(with_sweep(a, sweep))))
    lines = flat(text)
    assert "NO CRITERIA" in lines and "OUTSIDE the validity domain" in lines
    assert "the analytical model does not apply here" in lines
    assert "No acceptance criteria were given" in lines


# ----------------------------------------------------------------------------- literal, long
LONG_NAME = "R [/bold] <b>x</b> " + "N" * 181  # 200 characters: the longest name a spec takes
LONG_SENSOR = "S" * 200
ESCAPES = "esc\x1b[2J\x1b]0;title\x07 rtl\u202eabc nul\x00"
HIDDEN = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\u200b-\u200f\u2028-\u202e\u2066-\u2069\ufeff]")


def long_names_spec(comment: int = 0):
    """Khepera III with 200-character names, markup, escapes, a 10,000-character description
    and, optionally, a comment line of ``comment`` characters."""
    import json

    text = load_spec("khepera3").source_text
    text = text.replace("name: Khepera III", f"name: {json.dumps(LONG_NAME)}", 1)
    start = text.index("description: >-")
    end = text.index("\n\n", start)
    description = "word " * 1000 + "D" * 5000
    text = text[:start] + f"description: {json.dumps(description)}" + text[end:]
    for old, new in (
        ("ds0", LONG_SENSOR),
        ("ds1", "<b>x</b>"),
        ("ds2", "[/bold]"),
        ("ds3", ESCAPES),
    ):
        text = text.replace(f"- name: {old}", f"- name: {json.dumps(new)}", 1)
    if comment:
        text = text.replace("schema:", f"# {'c' * comment}\nschema:", 1)
    return parse_spec(text, "long.yaml")


@pytest.fixture(scope="module")
def long_names() -> tuple[Assessment, str, bytes]:
    a = quick_assessment(long_names_spec())
    html = render_html(a)
    return a, html, render_pdf(html)


def text_origins(pdf: bytes) -> list[tuple[int, float, float, str]]:
    """(page, x [pt], page width [pt], text) of every text run pypdf finds."""
    found = []
    for number, page in enumerate(pypdf.PdfReader(BytesIO(pdf)).pages, start=1):
        width = float(page.mediabox.width)

        def visit(text, cm, tm, font, size, number=number, width=width):
            if text.strip():
                found.append((number, tm[4] * cm[0] + tm[5] * cm[2] + cm[4], width, text))

        page.extract_text(visitor_text=visit)
    return found


@pytest.mark.slow
def test_spec_strings_are_shown_literally_in_the_pdf(long_names):
    a, html, pdf = long_names
    assert a.spec.sensor_names[:4] == (LONG_SENSOR, "<b>x</b>", "[/bold]", ESCAPES)
    text, _ = pdf_text(pdf)
    assert "<b>x</b>" in text and "[/bold]" in text  # markup of HTML and of rich, as text
    # Terminal escapes, bell, NUL and the right-to-left override as visible escapes:
    assert r"esc\x1b[2J\x1b]0;title\x07 rtl\u202eabc nul\x00" in flat(text)
    assert HIDDEN.findall(html) == [] and HIDDEN.findall(text) == []
    # The 200-character names wrap inside their cells and lines; joined again they are whole.
    joined = re.sub(r"\s+|↪", "", text)
    assert LONG_SENSOR in joined and LONG_NAME.replace(" ", "") in joined
    # The description is cut on the cover with a note; the listing has all of it.
    assert "description cut: 600 of 10,000 characters shown" in flat(text)


@pytest.mark.slow
def test_tables_stay_on_the_page_whatever_the_name_lengths(long_names):
    _, html, pdf = long_names
    text, pages = pdf_text(pdf)
    assert 6 <= pages <= 40
    # No text run starts off the page (the sensor and derivative tables pushed their number
    # columns to x > 1000 pt before). The GSN figure's page is left out: its SVG text has
    # coordinates in the figure's own frame.
    origins = text_origins(pdf)
    gsn_page = next(p for p, _, _, t in origins if "Safety argument" in t)
    off = [(p, round(x), t) for p, x, width, t in origins if p != gsn_page and not 0 <= x < width]
    assert off == []
    # The long names forced fixed column widths on the sensor table; numbers never wrap.
    assert '<table class="data compact fixed">' in html
    assert "0.016 0 0" in flat(text)  # ds0's weight, sigma and bias, each whole


@pytest.mark.slow
def test_listing_is_wrapped_and_capped_so_rendering_stays_linear():
    from html import unescape

    from safetykit.report.text import CONTINUATION, LISTING_MAX_LINES, LISTING_WIDTH

    # A comment line of n characters adds at most n characters to the HTML (and at most
    # the listing cap); and no line of the listing is longer than LISTING_WIDTH plus the
    # continuation mark, so the renderer never breaks a long word (quadratic in weasyprint:
    # 100,000 characters added 43 s, 1,000,000 never finished).
    sizes = {}
    for n in (0, 10_000, 100_000, 1_000_000):
        html = render_html(quick_assessment(long_names_spec(n)))
        listing = unescape(html.split('<pre class="listing">', 1)[1].split("</pre>", 1)[0])
        assert max(len(line) for line in listing.split("\n")) <= LISTING_WIDTH + len(CONTINUATION)
        sizes[n] = len(html)
    cap = LISTING_MAX_LINES * (LISTING_WIDTH + len(CONTINUATION) + 1)
    for n in (10_000, 100_000, 1_000_000):
        assert 0 < sizes[n] - sizes[0] <= min(1.05 * n, cap), n
    # 1,000,000 characters make 10,001 listing lines, the rest of the spec a few hundred:
    assert re.search(r"listing cut: the first 1,200 of 10,\d{3} lines shown", html)


def test_numbers_below_the_floor_print_as_zero():
    from safetykit.report.text import DISPLAY_FLOOR, fmt, limit_text

    assert DISPLAY_FLOOR == 1e-12
    assert fmt(8.341e-266) == "0" and fmt(-3e-17) == "0" and fmt(0.0) == "0"
    assert fmt(1e-12) == "1e-12" and fmt(-2.5e-9) == "-2.5e-09" and fmt(0.012345678) == "0.01235"
    assert fmt(None) == "–" and fmt(float("nan")) == "–" and fmt(7) == "7" and fmt(True) == "yes"
    assert fmt(1e-13, floor=0.0) == "1e-13"
    assert limit_text("max", 1e-15) == "≤ 1e-15"  # a spec's limit is shown as given


def test_literal_makes_hidden_characters_visible_and_keeps_the_rest():
    from safetykit.report.text import listing, literal, literal_copy

    assert literal("a\x1b[31mb\x00\u202ec\td\ne") == "a\\x1b[31mb\\x00\\u202ec\td\ne"
    plain = "Khepera III — ds0 <b>x</b> [/bold] $x$"
    assert literal(plain) is plain
    spec = load_spec("khepera3")
    assert literal_copy(spec) is spec  # nothing to change: the same object
    shown = literal_copy(spec.with_values({"sensors[3].name": "a\x07b"}))
    assert shown.sensor_names[3] == "a\\x07b" and shown.sensor_names[2] == "ds2"
    text, note = listing("x" * 250 + "\r\ny", width=100, max_lines=10)
    assert text.split("\n") == ["x" * 100, "↪ " + "x" * 100, "↪ " + "x" * 50, "y"] and not note
