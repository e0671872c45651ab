#!/usr/bin/env bash
# The first reduced-scale study (superseded by experiments/study_v2.sh), as it was run: five
# tasks, 3 scratch seeds, ONE base seed per edge, continual runs planned on the paper's cost
# model over its cost matrix file. Kept so that its committed records (results/study_small) can
# be reproduced; resumable: rerun the same command and only what is missing runs.
#   bash experiments/study_small.sh [STAGE ...]     # default: scratch matrix continual report
set -euo pipefail
cd "$(dirname "$0")/.."
export PY=${PY:-.venv/bin/python} SEEDS=${SEEDS:-0,1,2} EXP="experiment=study_small ${EXTRA:-}"
export LAUNCH="hydra/launcher=local hydra.launcher.n_jobs=${JOBS:-2}"
# one base seed per edge; the continual runs keep the experiment's jobs
export MATRIX_SEEDS=0 COST_MODEL=paper PLAN_MATRIX=costs.csv CONTINUAL_JOBS=
exec bash experiments/stages.sh "$@"
