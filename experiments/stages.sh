#!/usr/bin/env bash
# The stages of a study, shared by study_small.sh and paper_mt10.sh. Every stage skips the
# runs already recorded, so rerunning after an interruption finishes only what is missing.
# Needs: PY, EXP (experiment and extra overrides), LAUNCH (launcher overrides), SEEDS.
set -euo pipefail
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
