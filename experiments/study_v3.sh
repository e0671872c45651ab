#!/usr/bin/env bash
# Study v3 on all of MT10 (docs/study_v3.md: the protocol, committed before its runs), resumable
# at any point: rerun the same command and only what is missing runs. Two jobs (one per core).
#   bash experiments/study_v3.sh                      # every stage, in order
#   bash experiments/study_v3.sh reuse scratch race   # some stages
# Stages: reuse (the calibration's scratch records of seeds 0-2, copied in: costs and references,
# not bases), scratch (seeds 3-4 of every task: the race's bases), race (the matrix, raced),
# plan (the optimal prediction, before any continual run), seeds (scratch seeds 5-10: shared by
# the rules), continual (optimal on the raced matrix file, scratch; online), report.
set -euo pipefail
cd "$(dirname "$0")/.."
export PY=${PY:-.venv/bin/python} EXP="experiment=study_v3 ${EXTRA:-}" STOP_AT=""
export LAUNCH="hydra/launcher=local hydra.launcher.n_jobs=${JOBS:-2}"
STORE=$($PY -m skill_builder experiment=study_v3 --cfg job --resolve | sed -n 's/^store: //p')
NEW_SEEDS=${NEW_SEEDS:-5,6,7,8,9,10}
[ $# -gt 0 ] || set -- reuse scratch race plan seeds continual report
for stage in "$@"; do
  case $stage in
    reuse)
      for run in results/calibration/rollout10k/runs/scratch__*; do
        for seed in "$run"/seed*; do
          dest="$STORE/runs/$(basename "$run")/$(basename "$seed")"
          [ -e "$dest/record.json" ] || { mkdir -p "$dest" && cp "$seed/record.json" "$seed/curve.csv" "$dest/"; }
        done
      done ;;
    scratch) SEEDS=3,4 bash experiments/stages.sh scratch ;;
    race | plan | report) bash experiments/stages.sh "$stage" ;;
    seeds) SEEDS=$NEW_SEEDS bash experiments/stages.sh scratch ;;
    continual)
      SEEDS=$NEW_SEEDS RULES=optimal,scratch PLAN_MATRIX=expected.csv bash experiments/stages.sh continual
      SEEDS=$NEW_SEEDS RULES=online bash experiments/stages.sh continual ;;
    *) echo "unknown stage '$stage'; allowed: reuse, scratch, race, plan, seeds, continual, report" >&2; exit 2 ;;
  esac
done
