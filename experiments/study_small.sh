#!/usr/bin/env bash
# The reduced-scale study, end to end, resumable: rerun the same command after an
# interruption and only what is missing runs. Two jobs in parallel (one per core).
#   bash experiments/study_small.sh            # all stages
#   SEEDS=0,1,2 JOBS=2 bash experiments/study_small.sh
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
SEEDS=${SEEDS:-0,1,2}
JOBS=${JOBS:-2}
EXTRA=${EXTRA:-}   # extra overrides for every stage, e.g. EXTRA="store=/elsewhere"
EXP="experiment=study_small $EXTRA"
LAUNCH="hydra/launcher=local hydra.launcher.n_jobs=$JOBS"
STORE=$($PY -m skill_builder $EXP --cfg job --resolve | sed -n 's/^store: //p')
echo "store: $STORE"

# 1. scratch skills for every task and seed; they run on to 0.95 so the records also give
#    the steps to every frontier threshold (0.80-0.95)
$PY -m skill_builder -m $EXP sweep=scratch seed=$SEEDS budget.stop_at=0.95 $LAUNCH
# 2. every base -> target transfer (seed 0), also on to 0.95
$PY -m skill_builder -m $EXP sweep=pairs seed=0 budget.stop_at=0.95 $LAUNCH
# 3. the matrix
$PY -m skill_builder $EXP mode=matrix
# 4. continual runs of every curriculum and seed, planned on that matrix
$PY -m skill_builder -m $EXP mode=continual curriculum=optimal,pessimal,random,scratch seed=$SEEDS \
  matrix="$STORE/matrix/costs.csv" $LAUNCH
# 5. every figure and the summary table, from the records alone
$PY -m skill_builder $EXP mode=report
