#!/usr/bin/env bash
# Set up safetykit on a fresh machine: the system libraries weasyprint needs (Pango, HarfBuzz
# subsetting; poppler-utils for looking at PDF pages), a virtual environment in .venv and the
# project with its test, numba and dask extras. Safe to run again.
set -euo pipefail
cd "$(dirname "$0")/.."

if ! ldconfig -p 2>/dev/null | grep -q libpangoft2-1.0 || ! ldconfig -p | grep -q libharfbuzz-subset; then
  if command -v apt-get >/dev/null 2>&1; then
    SUDO=""
    [ "$(id -u)" -eq 0 ] || SUDO="sudo"
    export DEBIAN_FRONTEND=noninteractive
    $SUDO apt-get update -qq
    $SUDO apt-get install -y -qq --no-install-recommends \
      libpango-1.0-0 libpangoft2-1.0-0 libharfbuzz-subset0 fonts-dejavu-core poppler-utils >/dev/null
  else
    echo "setup: install Pango and libharfbuzz-subset0 for weasyprint with your package manager" >&2
  fi
fi

PYTHON="${PYTHON:-python3}"
[ -x .venv/bin/python ] || "$PYTHON" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e ".[test,dist]"
# Compile the simulator's numba kernel into its on-disk cache once, here, rather than in the
# first assessment (or in every test process of a fresh clone): about 25 s on 2 cores.
.venv/bin/python -c "from safetykit.sim.engine import warm_up; print(f'setup: simulator kernel compiled in {warm_up():.0f} s')"
echo "setup: done; the command line is .venv/bin/safetykit"
