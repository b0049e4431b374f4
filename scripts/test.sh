#!/usr/bin/env bash
# Set up, then run the whole test suite (lint and type checks included).
# pytest's exit code 5 ("no tests collected") is a failure here, not a pass.
set -uo pipefail
cd "$(dirname "$0")/.."
bash scripts/setup.sh || exit 1
.venv/bin/ruff check . || exit 1
.venv/bin/ruff format --check . || exit 1
.venv/bin/mypy || exit 1
# The documentation site, warnings as errors, and its doctests (nox -s docs; ~15 s).
.venv/bin/nox -s docs || exit 1
# The suite runs on every core (pytest-xdist's -n auto); SEADESIGN_TEST_PROCESSES=N sets
# the number of test processes, 0 runs it in this process.
.venv/bin/python -m pytest -n "${SEADESIGN_TEST_PROCESSES:-auto}" "$@"
rc=$?
if [ "$rc" -eq 5 ]; then
  echo "test: pytest collected no tests" >&2
  exit 1
fi
exit "$rc"
