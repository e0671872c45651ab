#!/usr/bin/env bash
# The reduced-scale study on one 2-core machine, end to end and resumable: rerun the same
# command after an interruption and only what is missing runs. Two jobs in parallel.
#   bash experiments/study_small.sh
#   SEEDS=0,1,2 JOBS=2 EXTRA="store=/elsewhere" bash experiments/study_small.sh
set -euo pipefail
cd "$(dirname "$0")/.."
export PY=${PY:-.venv/bin/python}
export SEEDS=${SEEDS:-0,1,2}
export EXP="experiment=study_small ${EXTRA:-}"
export LAUNCH="hydra/launcher=local hydra.launcher.n_jobs=${JOBS:-2}"
exec bash experiments/stages.sh
