"""The project's documentation in docs/: generated pages current, citations resolvable.

Sources of truth: the pydantic schema (docs/spec-reference.md is generated from it), the
typer app (docs/cli.md must name every command and option), and the citations in the code,
specs, templates, tests and benchmarks (each cited page and erratum label must exist).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest
import typer

from safetykit.cli import app
from safetykit.spec import parse_spec
from safetykit.spec.reference import spec_fields, spec_reference_markdown
from safetykit.spec.yamlsafe import parse_yaml

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
CITING = ("safetykit", "robots", "templates", "tests", "benchmarks")
PRODUCT = ("safetykit", "robots", "templates")
TEXT_SUFFIXES = {".py", ".yaml", ".yml", ".j2", ".html", ".css", ".md", ".txt", ".toml"}
# Lower-case names only: the project's pages are lower case, and a third party's docs/API.md
# (cited as a source in robots/double3.yaml) is not one of them.
DOC_CITATION = re.compile(r"(?<![\w/.-])docs/([a-z0-9_-]+\.md)")
# "docs/model.md E11", "docs/model.md, E9", "docs/model.md (errata E10-E14", "E7, E8".
ERRATA_CITATION = re.compile(
    r"docs/model\.md[\s,(]*(?:errat(?:um|a)\s+)?(E\d+(?:\s*(?:,|-|and)\s*E\d+)*)"
)
ITEM_CITATION = re.compile(r"docs/model\.md,?\s+(?:corrected\s+)?item\s+(\d+)")
OUTSIDE_FILES = re.compile(
    r"shared/|MODEL\.md|SIMULATOR\.md|CONTRACTS\.md|ARCHITECTURE\.md|(?<![\w/])robots\.md"
)
GUIDE_SPEC = re.compile(r"<!--\s*guide-spec\s*-->\s*```yaml\n(.*?)```", re.DOTALL)


def _files(folders: tuple[str, ...]) -> list[Path]:
    """Text files under the given top-level folders (no caches, no binaries)."""
    found = []
    for folder in folders:
        for path in sorted((ROOT / folder).rglob("*")):
            if path.is_file() and path.suffix in TEXT_SUFFIXES and "__pycache__" not in path.parts:
                found.append(path)
    return found


def _texts(folders: tuple[str, ...]) -> dict[Path, str]:
    return {path: path.read_text(encoding="utf-8", errors="replace") for path in _files(folders)}


def test_spec_reference_is_current():
    """docs/spec-reference.md is generated from the schema; a stale copy misleads users."""
    expected = spec_reference_markdown()
    current = (DOCS / "spec-reference.md").read_text(encoding="utf-8")
    assert current == expected, "regenerate with .venv/bin/python scripts/spec_reference.py"


def test_spec_reference_is_deterministic():
    """Same schema, same bytes: the check above must not depend on dict or set order."""
    assert spec_reference_markdown() == spec_reference_markdown()


def test_every_cited_doc_exists():
    """Docstrings, specs and tests point readers at docs/<page>.md: every such page must exist."""
    missing = {}
    for path, text in _texts(CITING).items():
        for name in DOC_CITATION.findall(text):
            if not (DOCS / name).is_file():
                missing.setdefault(f"docs/{name}", str(path.relative_to(ROOT)))
    assert not missing, f"cited but missing (page: first citing file): {missing}"


def _model_labels() -> set[str]:
    """Erratum labels that docs/model.md defines as a heading or a bold list label."""
    text = (DOCS / "model.md").read_text(encoding="utf-8")
    headings = re.findall(r"^#+\s+(E\d+)\b", text, re.MULTILINE)
    bold = re.findall(r"^\s*(?:[-*]\s+)?\*\*(E\d+)\b", text, re.MULTILINE)
    return set(headings) | set(bold)


def test_every_cited_erratum_is_defined():
    """ "docs/model.md E11" is a promise that E11 is explained there, under that label."""
    defined = _model_labels()
    cited: dict[str, str] = {}
    for path, text in _texts(CITING).items():
        for run in ERRATA_CITATION.findall(text):
            for label in re.findall(r"E\d+", run):  # a range "E10-E14" cites its endpoints
                cited.setdefault(label, str(path.relative_to(ROOT)))
    assert cited, "the pattern finds no citation at all: it is out of date"
    undefined = {label: where for label, where in cited.items() if label not in defined}
    assert not undefined, f"erratum labels cited but not defined in docs/model.md: {undefined}"


def test_every_cited_corrected_item_is_defined():
    """ "corrected item 6" must be item 6 of the numbered list of the corrected variant."""
    text = (DOCS / "model.md").read_text(encoding="utf-8")
    section = text.split("## Variant `corrected`", 1)[1].split("\n## ", 1)[0]
    items = {int(n) for n in re.findall(r"^(\d+)\.\s", section, re.MULTILINE)}
    cited = {int(n) for text in _texts(CITING).values() for n in ITEM_CITATION.findall(text)}
    assert 6 in items and "sensitivit" in section.split("\n6.", 1)[1].split("\n", 1)[0]
    assert cited <= items, f"items cited but not in the corrected list: {cited - items}"


def test_product_names_no_file_outside_the_repository():
    """The package, specs and templates ship without the design notes: cite docs/ instead."""
    found = [
        f"{path.relative_to(ROOT)}:{number}: {line.strip()}"
        for path, text in _texts(PRODUCT).items()
        for number, line in enumerate(text.splitlines(), 1)
        if OUTSIDE_FILES.search(line)
    ]
    assert not found, "references to files outside the repository:\n" + "\n".join(found)


def _guide_yaml() -> str:
    blocks = GUIDE_SPEC.findall((DOCS / "guide.md").read_text(encoding="utf-8"))
    assert len(blocks) == 1, "docs/guide.md needs one ```yaml block after <!-- guide-spec -->"
    return blocks[0]


def _key_paths(data, prefix: str = "") -> set[str]:
    """Key paths of parsed YAML in the reference's notation (``[]`` for list items)."""
    paths = set()
    if isinstance(data, dict):
        for key, value in data.items():
            path = f"{prefix}.{key}" if prefix else str(key)
            paths |= {path} | _key_paths(value, path)
    elif isinstance(data, list):
        for value in data:
            paths |= _key_paths(value, prefix + "[]")
    return paths


def test_guide_spec_is_a_valid_spec():
    """The guide's final spec is what readers copy: it must validate as written."""
    spec = parse_spec(_guide_yaml(), "docs/guide.md")
    assert spec.name and spec.acceptance and len(spec.sensors) >= 2


def test_guide_spec_names_only_documented_keys():
    """Every key the guide uses is a key of the spec reference (no undocumented key)."""
    documented = {field.path for field in spec_fields()}
    free = {field.path for field in spec_fields() if field.type == "any"}  # e.g. a matrix
    used = _key_paths(parse_yaml(_guide_yaml()).data)
    unknown = {p for p in used if p not in documented and not any(p.startswith(f) for f in free)}
    assert not unknown, f"keys not in docs/spec-reference.md: {sorted(unknown)}"


def _commands() -> dict:
    """The app's click group (key ``""``) and its subcommands, by name.

    typer vendors its own click, so the objects are checked by their attributes, not by
    ``isinstance`` against an installed click.
    """
    group = typer.main.get_command(app)
    commands = getattr(group, "commands", None)
    assert commands, "the typer app is expected to be a group of subcommands"
    return {"": group, **commands}


def _names(command) -> set[str]:
    """Option names (``--quick`` and ``--no-quick``) and argument names (``SPEC``)."""
    names = set()
    for param in command.params:
        if param.param_type_name == "option":
            names |= set(param.opts) | set(param.secondary_opts)
        elif param.name:
            names.add(param.name.upper())
    return names


@pytest.mark.parametrize("command", sorted(_commands()))
def test_cli_doc_names_every_command_and_option(command):
    """docs/cli.md is the command line's reference: every command and option must be in it."""
    text = (DOCS / "cli.md").read_text(encoding="utf-8")
    command_object = _commands()[command]
    if command:
        assert f"safetykit {command}" in text, f"command {command!r} is not in docs/cli.md"
    missing = {name for name in _names(command_object) if f"`{name}" not in text}
    assert not missing, f"{command or 'safetykit'}: options not in docs/cli.md: {sorted(missing)}"
