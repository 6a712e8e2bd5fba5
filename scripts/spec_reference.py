"""Write docs/spec-reference.md from the robot spec's pydantic schema.

Run ``.venv/bin/python scripts/spec_reference.py`` after changing ``safetykit/spec/schema.py``;
``--check`` only reports (exit 1) whether the committed page is out of date.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from safetykit.spec.reference import spec_reference_markdown

TARGET = Path(__file__).resolve().parent.parent / "docs" / "spec-reference.md"


def main(argv: list[str] | None = None) -> int:
    """Write (or with ``--check`` compare) the spec reference; the exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true", help="compare only; exit 1 if stale")
    args = parser.parse_args(argv)
    text = spec_reference_markdown()
    if args.check:
        current = TARGET.read_text(encoding="utf-8") if TARGET.exists() else ""
        if current != text:
            print(f"{TARGET} is out of date: run scripts/spec_reference.py", file=sys.stderr)
            return 1
        return 0
    TARGET.write_text(text, encoding="utf-8")
    print(f"wrote {TARGET}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
