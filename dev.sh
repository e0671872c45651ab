#!/usr/bin/env bash
# One entry point that installs what it needs, then runs. Needs only Python 3.11 and pip.
#   bash dev.sh demo [overrides]   the main job (the whole method on the demo preset)
#   bash dev.sh test [pytest args] the default test suite, in parallel (add "-m slow" for the long tests;
#                                  TEST_WORKERS=N for N workers, TEST_WORKERS=0 for one process)
#   bash dev.sh install | lint | bench | study
set -euo pipefail
cd "$(dirname "$0")"
VENV=${VENV:-.venv}
PY="$VENV/bin/python"

ensure() {
  [ -x "$PY" ] || python3 -m venv "$VENV"
  local stamp="$VENV/.installed-$(sha256sum pyproject.toml | cut -c1-16)"
  if [ ! -f "$stamp" ]; then
    "$PY" -m pip install -q --upgrade pip
    # torch is pinned to the CPU build in pyproject.toml; docs/install.md for GPU machines
    "$PY" -m pip install -q -e '.[dev]'
    touch "$stamp"
  fi
}

cmd=${1:-demo}
[ $# -gt 0 ] && shift
case "$cmd" in
  install) ensure ;;
  demo) ensure; exec "$PY" -m skill_builder "$@" ;;
  # the default suite on TEST_WORKERS parallel workers (pytest-xdist; 2 = this machine's cores)
  test) ensure; exec "$PY" -m pytest -q -n "${TEST_WORKERS:-2}" --dist worksteal "$@" ;;
  lint) ensure; "$VENV/bin/ruff" check . && "$VENV/bin/ruff" format --check . ;;
  bench) ensure; exec "$PY" tools/bench.py "$@" ;;
  study) ensure; exec bash experiments/study_v2.sh "$@" ;;
  *) echo "unknown command '$cmd'; allowed: install, demo, test, lint, bench, study" >&2; exit 2 ;;
esac
