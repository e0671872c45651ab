#!/usr/bin/env bash
# The stages of a study, by name: every recipe in experiments/ names its experiment and its
# stages and runs them here. Every stage skips the runs already recorded and a killed run
# resumes from its checkpoint, so rerunning after an interruption finishes only what is missing.
#   EXP="experiment=NAME" bash experiments/stages.sh [STAGE ...]   # default: scratch matrix continual report
# Stages:
#   scratch        every task and seed (SEEDS), on to 0.95 so the records also give the steps to
#                  every frontier threshold (0.80-0.95)
#   matrix         every ordered pair, transfer seed k cloning the seed-k scratch skill (MATRIX_SEEDS),
#                  then the matrices (`mode=matrix`: C, A, p, the expected costs)
#   race           the matrix raced instead (`mode=matrix matrix_schedule=race`, RACE_JOBS runs at
#                  a time, default 2): only what the optimal tree needs, then the matrices
#   plan           the optimal plan and its predictive distribution on the store's records
#                  (`mode=plan`), before the continual runs
#   continual      continual runs of every rule (RULES) and seed (SEEDS), planned on the store's
#                  records (the experiment's cost model) unless COST_MODEL / PLAN_MATRIX say otherwise
#   ablations      one store each under <store>/ablations/ that sees the main store's scratch runs
#                  and skills: every pair at base seed 0 under each of ABLATIONS (transfer settings),
#                  and the optimal rule on SEEDS without rejection, planned on the main matrix
#   out_of_sample  the optimal rule on NEW_SEEDS (default 100-109), none of whose runs are in the
#                  records the plan is made from, one job at a time, in <store>/out_of_sample (a
#                  store that sees every main run), planned on the main matrix
#   report         every figure and table, from the records alone (`mode=report`)
#   skills         prints only the skill folders later stages need (the scratch runs' 0.9
#                  snapshots: every transfer and continual run starts from one), for committing
#                  them, which .gitignore leaves out
# Environment:
#   EXP            the experiment and any extra overrides (required), e.g. "experiment=study_v2"
#   PY             the interpreter (default .venv/bin/python)
#   LAUNCH         the launcher overrides of every sweep (default none: Hydra's basic launcher)
#   SEEDS          scratch and continual seeds (default 0,1,2)
#   STOP_AT        where the scratch stage's runs stop (default 0.95, for the frontier; empty: at
#                  the threshold)
#   MATRIX_SEEDS   the matrix's base seeds (default: the experiment's matrix_seeds)
#   RULES          the continual stage's curricula (default optimal,pessimal,random,scratch;
#                  empty: the experiment's curriculum)
#   CONTINUAL_JOBS the continual runs' `jobs` (default 1: the launcher already runs them in
#                  parallel; empty: the experiment's)
#   COST_MODEL     the continual runs' `curriculum.cost_model` (default: the experiment's)
#   PLAN_MATRIX    a file in <store>/matrix/ the continual runs plan on (e.g. costs.csv; default:
#                  none, the plan is made from the store's records)
#   ABLATIONS      the ablation sweeps' transfer settings, one word each, commas joining the
#                  settings of one ablation (default "warmup=false value_init=base
#                  obs_norm=copy,obs_norm_update=continue")
#   NEW_SEEDS      out_of_sample's seeds (default 100,...,109)
#   DRY_RUN=1      print each command instead of running it (the store is still read)
# EXP and LAUNCH are split into words on purpose: each holds several overrides.
set -euo pipefail

STAGES="scratch matrix race plan continual ablations out_of_sample report skills"

# Everything runs inside main: bash parses the whole function first, so editing this file
# while a study is running cannot change what the running instance does.
main() {
  local stages=${*:-scratch matrix continual report} stage cfg
  for stage in $stages; do
    [[ " $STAGES " == *" $stage "* ]] || { echo "unknown stage '$stage'; allowed: ${STAGES// /, }" >&2; exit 2; }
  done
  : "${EXP:?set EXP to the experiment and its overrides, e.g. EXP=experiment=study_v2}"
  cd "$(dirname "$0")/.."
  PY=${PY:-.venv/bin/python}
  LAUNCH=${LAUNCH:-}
  SEEDS=${SEEDS:-0,1,2}
  RULES=${RULES-optimal,pessimal,random,scratch}
  CONTINUAL_JOBS=${CONTINUAL_JOBS-1}
  cfg=$($PY -m skill_builder $EXP --cfg job --resolve)
  STORE=$(sed -n 's/^store: //p' <<<"$cfg")
  MATRIX_SEEDS=${MATRIX_SEEDS:-$($PY -c "import sys, yaml; print(','.join(map(str, yaml.safe_load(sys.stdin)['matrix_seeds'])))" <<<"$cfg")}
  [ "$stages" = skills ] || echo "store: $STORE; matrix seeds: $MATRIX_SEEDS; stages: $stages"
  for stage in $stages; do
    [ "$stage" = skills ] || echo "== $stage"
    "stage_$stage"
  done
}

run() {  # the command, or with DRY_RUN=1 its words
  if [ "${DRY_RUN:-0}" = 1 ]; then echo "$*"; else "$@"; fi
}

continual_runs() {  # RULES SEEDS [OVERRIDE ...]: `mode=continual` runs of every rule and seed
  local rules=$1 seeds=$2
  shift 2
  run $PY -m skill_builder -m $EXP mode=continual ${rules:+"curriculum=$rules"} "seed=$seeds" "$@"
}

# A store under the main one that sees its skills and its runs matching $2 (default: the scratch
# runs) through symlinks; prints its path.
side_store() {
  local dir="$STORE/$1" up=${1//[^\/]/} run
  if [ "${DRY_RUN:-0}" != 1 ]; then
    up=$(printf '../%.0s' $(seq 0 ${#up}))
    mkdir -p "$dir/runs"
    [ -e "$dir/skills" ] || ln -s "${up}skills" "$dir/skills"
    for run in "$STORE"/runs/${2:-scratch__*}; do
      [ -e "$dir/runs/$(basename "$run")" ] || ln -s "../${up}runs/$(basename "$run")" "$dir/runs/$(basename "$run")"
    done
  fi
  echo "$dir"
}

stage_scratch() {
  local stop_at=${STOP_AT-0.95}
  run $PY -m skill_builder -m $EXP sweep=scratch "seed=$SEEDS" ${stop_at:+"budget.stop_at=$stop_at"} $LAUNCH
}

stage_matrix() {
  run $PY -m skill_builder -m $EXP sweep=pairs "seed=$MATRIX_SEEDS" budget.stop_at=0.95 $LAUNCH
  run $PY -m skill_builder $EXP mode=matrix
}

stage_race() {
  run $PY -m skill_builder $EXP mode=matrix matrix_schedule=race "jobs=${RACE_JOBS:-2}"
}

stage_plan() {
  run $PY -m skill_builder $EXP mode=plan curriculum=optimal
}

stage_continual() {
  continual_runs "$RULES" "$SEEDS" ${CONTINUAL_JOBS:+"jobs=$CONTINUAL_JOBS"} \
    ${COST_MODEL:+"curriculum.cost_model=$COST_MODEL"} ${PLAN_MATRIX:+"matrix=$STORE/matrix/$PLAN_MATRIX"} $LAUNCH
}

# An ablation store sees the main store's scratch runs and skills: its transfers differ only in
# the transfer settings, which are in their config hash.
stage_ablations() {
  local name dir
  for name in ${ABLATIONS:-warmup=false value_init=base obs_norm=copy,obs_norm_update=continue}; do
    dir=$(side_store "ablations/${name//[=,]/-}")
    # shellcheck disable=SC2046  # one override per comma-separated setting
    run $PY -m skill_builder -m $EXP sweep=pairs seed=0 "store=$dir" $(printf "transfer.%s " ${name//,/ }) $LAUNCH
  done
  dir=$(side_store ablations/rejection-false)
  # every seed of the main optimal runs: only a seed whose run rejected a transfer can differ
  continual_runs optimal "$SEEDS" jobs=1 "store=$dir" transfer.rejection=false "matrix=$STORE/matrix/expected.csv" $LAUNCH
}

stage_out_of_sample() {
  local dir
  dir=$(side_store out_of_sample "*")
  continual_runs optimal "${NEW_SEEDS:-100,101,102,103,104,105,106,107,108,109}" jobs=1 "store=$dir" \
    "matrix=$STORE/matrix/expected.csv" hydra/launcher=local hydra.launcher.n_jobs=1
}

stage_report() {
  run $PY -m skill_builder $EXP mode=report
}

stage_skills() {
  $PY - "$STORE" <<'PY'
import sys
from pathlib import Path

from skill_builder.learn.jobs import threshold_skill
from skill_builder.store.layout import scratch_dirs, skills_dir
from skill_builder.store.records import read_record

store = Path(sys.argv[1])
for folder in scratch_dirs(store, "*"):
    name = threshold_skill(read_record(folder), 0.9)  # its 0.9 snapshot, or its skill if it stopped there
    skill = skills_dir(store) / (name or "")
    if name and skill.is_dir():
        print(skill.relative_to(Path.cwd()) if skill.is_relative_to(Path.cwd()) else skill)
PY
}

main "$@"; exit
