#!/usr/bin/env bash
# The README's test command: create .venv, install nearlimits with its test extras, run ruff and pytest.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PYTHON:-python3}
[ -x .venv/bin/python ] || "$PY" -m venv .venv
.venv/bin/python -m pip install -q --upgrade pip
.venv/bin/python -m pip install -q -e ".[test]"
if [ -x scripts/install-browser.sh ]; then bash scripts/install-browser.sh; fi
# The linter first (settings in pyproject.toml): a lint error fails the run before the tests start.
.venv/bin/ruff check .
# Two workers; --dist loadgroup keeps each file that shares a module fixture on one worker (tests/conftest.py).
exec .venv/bin/python -m pytest -n 2 --dist loadgroup -q "$@"
