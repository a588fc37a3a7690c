#!/usr/bin/env bash
# Runs the test suite (installs whatever is missing first). Extra arguments go to pytest.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
"$here/scripts/bootstrap.sh"
cd "$here"
py_paths=(); for p in python tools tests benchmarks scripts; do [ -e "$p" ] && py_paths+=("$p"); done
.venv/bin/ruff check "${py_paths[@]}"
.venv/bin/ruff format --check "${py_paths[@]}"
find cpp -name '*.[ch]pp' -print0 | xargs -0 .venv/bin/clang-format --dry-run --Werror
.venv/bin/mypy
# one pytest worker per core (pytest-xdist); `-n 0` among the arguments runs them in one process
exec .venv/bin/python -m pytest -n auto "$@"
