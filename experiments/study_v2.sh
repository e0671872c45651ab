#!/usr/bin/env bash
# The second reduced-scale study (docs/results.md, "Study v2"), resumable at any point (rerun the
# same command and only what is missing runs). Two jobs in parallel (one per core).
#   bash experiments/study_v2.sh                      # scratch matrix continual ablations report
#   bash experiments/study_v2.sh scratch matrix       # some stages, in this order
#   JOBS=2 EXTRA="store=/elsewhere" bash experiments/study_v2.sh
# The stages (experiments/stages.sh): scratch (10 seeds, on to 0.95), matrix (every ordered pair,
# base seeds 0-2, capped at the target's scratch cost), continual (optimal, pessimal, random,
# scratch; 10 seeds), ablations (no warm-up, the base's critic, the copied normaliser: every
# pair, base seed 0; no rejection: optimal, 10 seeds), out_of_sample (optimal on 10 seeds none of
# whose runs are in the records: NEW_SEEDS, default 100-109), report; `skills` prints the skill
# folders a fresh clone needs:  git add results/study_v2 && git add -f $(bash experiments/study_v2.sh skills)
set -euo pipefail
cd "$(dirname "$0")/.."
export PY=${PY:-.venv/bin/python} SEEDS=${SEEDS:-0,1,2,3,4,5,6,7,8,9} EXP="experiment=study_v2 ${EXTRA:-}"
export LAUNCH="hydra/launcher=local hydra.launcher.n_jobs=${JOBS:-2}"
[ $# -gt 0 ] || set -- scratch matrix continual ablations report
exec bash experiments/stages.sh "$@"
