#!/usr/bin/env bash
# The second reduced-scale study (README, "Study v2"), resumable at any point: every stage skips
# the runs already recorded and a killed run resumes from its checkpoint, so rerunning the same
# command finishes only what is missing. Two jobs in parallel (one per core).
#   bash experiments/study_v2.sh                      # every stage
#   bash experiments/study_v2.sh scratch matrix       # some stages, in this order
#   JOBS=2 EXTRA="store=/elsewhere" bash experiments/study_v2.sh
# Stages: scratch (10 seeds, on to 0.95), matrix (every ordered pair, base seeds 0-2, capped at
# the target's scratch cost), continual (optimal, pessimal, random, scratch; 10 seeds), ablations
# (no warm-up, the base's critic, the copied normaliser: every pair, base seed 0; no rejection:
# optimal, 3 seeds), report.
set -euo pipefail
cd "$(dirname "$0")/.."
PY=${PY:-.venv/bin/python}
SEEDS=${SEEDS:-0,1,2,3,4,5,6,7,8,9}
EXP="experiment=study_v2 ${EXTRA:-}"
LAUNCH="hydra/launcher=local hydra.launcher.n_jobs=${JOBS:-2}"
STORE=$($PY -m skill_builder $EXP --cfg job --resolve | sed -n 's/^store: //p')
STAGES=${*:-scratch matrix continual ablations report}
echo "store: $STORE; stages: $STAGES"

# An ablation store sees the main store's scratch runs and skills (its transfers differ only in
# the transfer settings, which are in their config hash).
ablation_store() {
  local dir="$STORE/ablations/$1"
  mkdir -p "$dir/runs"
  [ -e "$dir/skills" ] || ln -s ../../skills "$dir/skills"
  for run in "$STORE"/runs/scratch__*; do
    [ -e "$dir/runs/$(basename "$run")" ] || ln -s "../../../runs/$(basename "$run")" "$dir/runs/$(basename "$run")"
  done
  echo "$dir"
}

for stage in $STAGES; do
  echo "== $stage"
  case "$stage" in
    scratch)
      $PY -m skill_builder -m $EXP sweep=scratch seed=$SEEDS budget.stop_at=0.95 $LAUNCH ;;
    matrix)
      # transfer seed k clones the seed-k scratch skill (at its 0.9 snapshot)
      $PY -m skill_builder -m $EXP sweep=pairs seed=0,1,2 budget.stop_at=0.95 $LAUNCH
      $PY -m skill_builder $EXP mode=matrix ;;
    continual)
      $PY -m skill_builder -m $EXP mode=continual curriculum=optimal,pessimal,random,scratch seed=$SEEDS jobs=1 $LAUNCH ;;
    ablations)
      for name in warmup=false value_init=base obs_norm=copy,obs_norm_update=continue; do
        dir=$(ablation_store "${name//[=,]/-}")
        # shellcheck disable=SC2046  # one override per comma-separated setting
        $PY -m skill_builder -m $EXP sweep=pairs seed=0 "store=$dir" $(printf "transfer.%s " ${name//,/ }) $LAUNCH
      done
      dir=$(ablation_store rejection-false)
      $PY -m skill_builder -m $EXP mode=continual curriculum=optimal seed=0,1,2 jobs=1 "store=$dir" \
        transfer.rejection=false "matrix=$STORE/matrix/expected.csv" $LAUNCH ;;
    report)
      $PY -m skill_builder $EXP mode=report ;;
    *)
      echo "unknown stage '$stage'; allowed: scratch, matrix, continual, ablations, report" >&2; exit 2 ;;
  esac
done
