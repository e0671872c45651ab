#!/usr/bin/env bash
# The paper's full-scale MT10 study on a Slurm cluster: 12M env steps per run, rejection 1.2M
# behind the scratch curve, 3 seeds. Every stage is a Hydra multirun through submitit (one
# Slurm array job per stage); rerun the script after any failure or preemption and only the
# missing runs are submitted (finished records are skipped, killed runs resume from their
# checkpoints). Compute estimate: see the README ("Full-scale MT10 on Slurm").
#   PARTITION=cpu ACCOUNT=myproj bash experiments/paper_mt10.sh
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
SEEDS=${SEEDS:-0,1,2}
PARTITION=${PARTITION:?set PARTITION to your Slurm partition}
EXTRA=${EXTRA:-}
EXP="experiment=paper_mt10 $EXTRA"
LAUNCH="hydra/launcher=slurm hydra.launcher.partition=$PARTITION hydra.launcher.timeout_min=${TIMEOUT_MIN:-1440}"
[ -n "${ACCOUNT:-}" ] && LAUNCH="$LAUNCH hydra.launcher.account=$ACCOUNT"
STORE=$($PY -m skill_builder $EXP --cfg job --resolve | sed -n 's/^store: //p')
echo "store: $STORE"

$PY -m skill_builder -m $EXP sweep=scratch seed=$SEEDS budget.stop_at=0.95 $LAUNCH
$PY -m skill_builder -m $EXP sweep=pairs seed=0 budget.stop_at=0.95 $LAUNCH
$PY -m skill_builder $EXP mode=matrix
$PY -m skill_builder -m $EXP mode=continual curriculum=optimal,pessimal,random,scratch seed=$SEEDS \
  matrix="$STORE/matrix/costs.csv" $LAUNCH
$PY -m skill_builder $EXP mode=report
