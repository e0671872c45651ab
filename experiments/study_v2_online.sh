#!/usr/bin/env bash
# The online rule on study v2's tasks and settings (docs/online.md): `curriculum=online` on 10
# seeds, in a store of its own that starts with a copy of study v2's scratch runs and their
# skills. The scratch arm of seed k is then the very run study v2's scratch rule of seed k
# learned each task with: online and scratch are paired by seed, and the scratch arms cost no
# training here (the online runs count their steps all the same). The scratch rule's 10 runs are
# study v2's, copied in (records and summaries) for the report's paired ratios. Resumable.
#   bash experiments/study_v2_online.sh                 # continual report
#   SEEDS=0 bash experiments/study_v2_online.sh continual
set -euo pipefail
cd "$(dirname "$0")/.."
STORE=${STORE:-results/study_v2_online} SOURCE=${SOURCE:-results/study_v2}
for task in reach-v3 button-press-topdown-v3 window-open-v3 drawer-close-v3; do
  if [ ! -d "$STORE/runs/scratch__$task" ]; then
    mkdir -p "$STORE/runs" "$STORE/skills"
    cp -r "$SOURCE/runs/scratch__$task" "$STORE/runs/"
    for skill in "$SOURCE"/skills/"$task"__from-scratch__*; do cp -r "$skill" "$STORE/skills/"; done
  fi
done
[ -d "$STORE/continual/scratch" ] || { mkdir -p "$STORE/continual" && cp -r "$SOURCE/continual/scratch" "$STORE/continual/"; }
export PY=${PY:-.venv/bin/python} SEEDS=${SEEDS:-0,1,2,3,4,5,6,7,8,9} RULES=online
export EXP="experiment=study_v2 store=$STORE logger.group=study_v2_online ${EXTRA:-}"
export LAUNCH="hydra/launcher=local hydra.launcher.n_jobs=${JOBS:-2}"
[ $# -gt 0 ] || set -- continual report
exec bash experiments/stages.sh "$@"
