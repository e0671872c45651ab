#!/usr/bin/env bash
# The paper's full-scale MT10 study on a Slurm cluster: 12M env steps per run, rejection 1.2M
# behind the scratch curve, 3 seeds. Every stage (experiments/stages.sh) is a Hydra multirun
# through submitit (one Slurm array per stage); rerun the script after any failure or
# preemption and only the missing runs are submitted (finished records are skipped, killed runs
# resume from their checkpoints). Compute estimate: docs/cluster.md.
#   PARTITION=cpu ACCOUNT=myproj bash experiments/paper_mt10.sh [STAGE ...]   # default: scratch matrix continual report
set -euo pipefail
cd "$(dirname "$0")/.."
export PY=${PY:-.venv/bin/python} SEEDS=${SEEDS:-0,1,2} EXP="experiment=paper_mt10 ${EXTRA:-}"
LAUNCH="hydra/launcher=slurm hydra.launcher.partition=${PARTITION:?set PARTITION to your Slurm partition}"
LAUNCH="$LAUNCH hydra.launcher.timeout_min=${TIMEOUT_MIN:-1440}"
[ -n "${ACCOUNT:-}" ] && LAUNCH="$LAUNCH hydra.launcher.account=$ACCOUNT"
export LAUNCH
exec bash experiments/stages.sh "$@"
