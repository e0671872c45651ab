#!/usr/bin/env bash
# The whole pipeline (experiments/stages.sh: scratch, matrix, continual, report) at a tiny budget
# (experiment=pipeline_tiny), once on Hydra's basic launcher and once through the Slurm
# launcher, then the two stores diffed (tools/compare_stores.py; exit 1 on a difference).
#   bash tools/slurm/local_cluster.sh up && export SLURM_CONF=/tmp/skill-builder-slurm/slurm.conf
#   bash experiments/pipeline_check.sh            # PARTITION=local, OUT=outputs/pipeline_check
# DRIVER=1 submits the Slurm half as a Slurm job of its own (tools/slurm/submit.sh) and waits
# for it, as a user who logs out would. Both stores start empty: OUT's earlier stores are
# removed first, so a rerun never compares old results.
set -euo pipefail
cd "$(dirname "$0")/.."
export PY=${PY:-$PWD/.venv/bin/python} SEEDS=${SEEDS:-0}
OUT=${OUT:-$PWD/outputs/pipeline_check}
SLURM="hydra/launcher=slurm hydra.launcher.partition=${PARTITION:-local} hydra.launcher.timeout_min=30"
rm -rf "$OUT/local" "$OUT/slurm"

stages() {  # $1: the run's name; the rest: launcher overrides
  local name=$1
  shift
  EXP="experiment=pipeline_tiny store=$OUT/$name/store outputs=$OUT/$name" LAUNCH="$*" bash experiments/stages.sh
}

time stages local
if [ "${DRIVER:-0}" = 1 ]; then
  job=$(EXP="experiment=pipeline_tiny store=$OUT/slurm/store outputs=$OUT/slurm" LAUNCH="$SLURM" \
    bash tools/slurm/submit.sh experiments/stages.sh)
  echo "driver job $job submitted; waiting for it"
  rc=outputs/slurm/driver-$job.rc  # submit.sh's driver writes its exit code there when it ends
  until [ -f "$rc" ]; do sleep 5; done
  [ "$(cat "$rc")" = 0 ] || { echo "error: driver job $job failed (exit $(cat "$rc")); see outputs/slurm/driver-$job.log" >&2; exit 1; }
else
  time stages slurm $SLURM
fi
[ -f "$OUT/slurm/store/report/summary.md" ] || { echo "error: the Slurm run wrote no report" >&2; exit 1; }
$PY tools/compare_stores.py "$OUT/local/store" "$OUT/slurm/store"
