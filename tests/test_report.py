"""The safety-case report: context (no weasyprint), HTML safety, URL confinement, the PDF.

The PDF is read back with pypdf: what an auditor sees must be what the Assessment holds.
"""

from __future__ import annotations

import dataclasses
import re
import shutil
import time
from io import BytesIO
from typing import Any

import pytest

from safetykit.errors import ReportError
from safetykit.fusion import resolve
from safetykit.pipeline import Options, assess
from safetykit.report import check_url, make_url_fetcher, render_html, render_pdf, templates_dir
from safetykit.report.context import build_context, build_fleet_context, criterion_rows
from safetykit.report.render import RefusedURL, render_fleet_pdf
from safetykit.results import (
    Assessment,
    FactorIndices,
    FaultCampaign,
    FaultEffect,
    LocalSensitivity,
    MorrisIndices,
    MorrisResult,
    OutputIndices,
    RankingEntry,
    SensitivityResult,
    SensorSensitivity,
    SobolResult,
)
from safetykit.sensitivity.sweep import sigma_sweep
from safetykit.spec import builtin_robots, load_spec, parse_spec

pypdf = pytest.importorskip("pypdf")

HOSTILE_NAME = "<b>{{ 7*7 }}</b>"


# ----------------------------------------------------------------------------- helpers
def quick_assessment(spec) -> Assessment:
    return assess(spec, Options(simulate=False, sensitivity=False))


def with_sweep(a: Assessment, sweep) -> Any:
    """The Assessment with a sweep: the field if the lead has added it, else a subclass."""
    if "sweep" in {f.name for f in dataclasses.fields(Assessment)}:
        return dataclasses.replace(a, sweep=sweep)

    @dataclasses.dataclass(frozen=True)
    class AssessmentWithSweep(Assessment):
        sweep: Any = None

    values = {f.name: getattr(a, f.name) for f in dataclasses.fields(a)}
    return AssessmentWithSweep(**values, sweep=sweep)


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
    order = sorted(spec.sensor_names, key=lambda n: -indices[n].ST)
    ranking = tuple(
        RankingEntry(
            sensor=n,
            rank=k + 1,
            score=round(0.3 - 0.02 * k, 3),
            score_interval=(0.25 - 0.02 * k, 0.35 - 0.02 * k),
            critical=k == 0,
            evidence=f"ST of E[CC] {indices[n].ST:.2f} (model Sobol)",
        )
        for k, n in enumerate(order)
    )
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
        ranking_rule="mean share of the sources' totals",
    )


def pdf_text(pdf: bytes) -> tuple[str, int]:
    reader = pypdf.PdfReader(BytesIO(pdf))
    text = "\n".join(page.extract_text() for page in reader.pages)
    return re.sub(r"[ \t]+", " ", text), len(reader.pages)


def flat(text: str) -> str:
    return re.sub(r"\s+", " ", text)


# ----------------------------------------------------------------------------- fixtures
@pytest.fixture(scope="module")
def khepera() -> Assessment:
    return quick_assessment(load_spec("khepera3"))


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
def bare_pdf(khepera) -> tuple[str, int]:
    return pdf_text(render_pdf(render_html(khepera)))


# ----------------------------------------------------------------------------- context
def test_context_holds_the_assessment_values_without_weasyprint(khepera):
    ctx = build_context(khepera)
    assert ctx["robot"] == "Khepera III"
    assert ctx["verdict"] == "FAIL"  # simulator criteria are not evaluated with --no-sim
    assert ctx["cover"]["sha256"] == khepera.spec_info.sha256
    assert len(ctx["summary"]["criteria"]) == len(khepera.criteria) == 18
    assert ctx["summary"]["passed"] == sum(c.passed for c in khepera.criteria) == 9
    assert ctx["simulation"] is None and ctx["sensitivity"] is None and ctx["ranking"] is None
    # The sweep's model curve needs no simulator: it is drawn even with --no-sim.
    assert ctx["analytic"]["sweep"]["points"] == 41
    assert ctx["limitations"]["not_run"] == ["the simulation", "the sensitivity analysis"]
    assert list(ctx["figures"]) == ["gsn", "robot", "correlation", "curves"]
    assert [f["number"] for f in ctx["figures"].values()] == [1, 2, 3, 4]
    time_row = ctx["analytic"]["rows"][0]
    assert time_row["time"] == f"{khepera.model.missions[0].expected_time_s:.4g}" == "16.89"
    assert ctx["appendix"]["spec_text"] == khepera.spec_info.text


def test_context_numbers_figures_in_document_order(full):
    ctx = build_context(full)
    assert list(ctx["figures"]) == ["gsn", "robot", "correlation", "curves", "sobol", "morris"]
    assert [f["label"] for f in ctx["figures"].values()] == [f"Figure {n}" for n in range(1, 7)]
    assert ctx["ranking"][0]["critical"] and ctx["summary"]["top_sensors"][0]["rank"] == 1
    claims = ctx["argument"]["claims"]
    assert [c["id"] for c in claims] == ["G2", "G3", "G4", "G5"]
    assert claims[2]["status"] == "met"  # p_miss is 0 at perfect sensing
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
    assert all(r["result"] == "FAIL" and r["value"] == "–" for r in sim)
    assert sim[-1]["bound_label"] == "95% lower"


def test_fleet_context_has_one_row_per_robot(khepera):
    ctx = build_fleet_context([khepera, khepera])
    assert ctx["count"] == 2
    assert ctx["rows"][0]["robot"] == "Khepera III" and ctx["rows"][0]["verdict"] == "FAIL"
    assert ctx["rows"][0]["top_sensor"] == "not run"


# ----------------------------------------------------------------------------- PDF content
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


def test_pdf_shows_the_ranking_and_every_figure_caption(full_pdf, full):
    text, _, ctx = full_pdf
    lines = flat(text)
    for entry in full.ranking:
        assert f"{entry.rank} {entry.sensor} {entry.score:.3g}" in lines
        assert flat(entry.evidence) in lines
    for figure in ctx["figures"].values():
        assert f"{figure['label']}: {figure['caption']}" in lines
    assert "Sobol indices, model" in lines and "Morris screening, model screening" in lines


def test_pdf_without_optional_parts_says_not_run(bare_pdf):
    text, pages = bare_pdf
    lines = flat(text)
    assert 6 <= pages <= 40
    assert "The simulation was not run in this assessment." in lines
    assert "The sensor ranking was not run in this assessment." in lines
    assert "The fused-sigma sweep was not run in this assessment." not in lines
    assert "Figure 1: Safety argument for Khepera III" in lines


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
    assert len(svgs) == 4  # GSN, robot, correlation, curves
    robot, heatmap = svgs[1], svgs[2]
    for svg in (robot, heatmap):  # not mathtext, not markup: the name, XML-escaped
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
def test_a_broken_template_raises_report_error(tmp_path, khepera, broken):
    folder = tmp_path / "templates"
    shutil.copytree(templates_dir(), folder)
    (folder / "safety_case.html.j2").write_text(broken)
    with pytest.raises(ReportError):
        render_html(khepera, folder)


def test_a_missing_templates_folder_raises_report_error(tmp_path, khepera):
    with pytest.raises(ReportError, match="does not exist"):
        render_html(khepera, tmp_path / "nowhere")


def test_fleet_pdf_is_one_page_with_every_robot(khepera):
    other = quick_assessment(load_spec("pioneer3dx"))
    text, pages = pdf_text(render_fleet_pdf([khepera, other]))
    assert pages == 1
    lines = flat(text)
    assert "Khepera III" in lines and "Pioneer 3-DX" in lines and "Fleet comparison" in lines
    assert "FAIL 9 / 18 0 (3 m)" in lines  # verdict, criteria passed, mission of Khepera III
    assert "simulation: collisions/km, time overhead, success rate" in lines


@pytest.mark.parametrize("robot", sorted(builtin_robots()))
def test_every_builtin_robot_renders_fast(robot):
    a = quick_assessment(load_spec(robot))
    start = time.perf_counter()
    pdf = render_pdf(render_html(a))
    assert time.perf_counter() - start < 10.0
    text, pages = pdf_text(pdf)
    assert a.spec.name in text and 6 <= pages <= 40


# ----------------------------------------------------------------------------- full pipeline
@pytest.fixture(scope="module")
def simulated() -> Any:
    """A small but complete Khepera III run: simulator, sensitivity, sweep with simulation."""
    spec = load_spec("khepera3")
    a = assess(spec, Options(episodes=40, quick=True))
    if getattr(a, "sweep", None) is not None:
        return a
    sweep = sigma_sweep(
        spec, fused=resolve(spec), variant="corrected", seed=0, with_simulation=True, quick=True
    )
    return with_sweep(a, sweep)


def test_simulated_report_shows_every_section(simulated):
    ctx = build_context(simulated)
    assert list(ctx["figures"]) == [
        "gsn", "robot", "correlation", "curves", "arena", "times", "sobol", "morris",
    ]  # fmt: skip
    pdf = render_pdf(render_html(simulated))
    text, pages = pdf_text(pdf)
    lines = flat(text)
    assert 6 <= pages <= 40
    assert "not run in this assessment" not in lines
    for figure in ctx["figures"].values():
        assert f"{figure['label']}: {figure['caption']}" in lines
    sim = simulated.simulation
    for i, (row, mission) in enumerate(zip(ctx["simulation"]["rows"], sim.missions, strict=True)):
        assert row["mission"] == f"{i} ({mission.length_m:g} m)"
        assert f"{row['mission']} {row['success']} {mission.timeouts} {row['time']}" in lines
    for entry in simulated.ranking:
        assert f"{entry.rank} {entry.sensor}" in lines
    for r in ctx["summary"]["criteria"]:
        row = f"{r['metric']} {r['source']} {r['mission']} {r['limit']} {r['value']} {r['bound']}"
        assert row in lines, row
    sweep_points = ctx["analytic"]["sweep"]["sim_points"]
    assert len(sweep_points) == 5 and sweep_points[0]["sigma"] == "0"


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
