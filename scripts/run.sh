#!/usr/bin/env bash
# The README's first command: create .venv, install nearlimits, run the main job.
# With no arguments the main job is the dashboard on built-in defaults (berline car, the
# Spielberg circuit): `nearlimits serve`. Any arguments are passed to `nearlimits` instead,
# e.g. `bash scripts/run.sh compare --out out/compare`.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e .
if [ "$#" -eq 0 ]; then
  exec .venv/bin/nearlimits serve
fi
exec .venv/bin/nearlimits "$@"
