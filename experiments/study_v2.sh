#!/usr/bin/env bash
# The second reduced-scale study (docs/results.md, "Study v2"), resumable at any point: every stage skips
# the runs already recorded and a killed run resumes from its checkpoint, so rerunning the same
# command finishes only what is missing. Two jobs in parallel (one per core).
#   bash experiments/study_v2.sh                      # every stage
#   bash experiments/study_v2.sh scratch matrix       # some stages, in this order
#   JOBS=2 EXTRA="store=/elsewhere" bash experiments/study_v2.sh
# Stages: scratch (10 seeds, on to 0.95), matrix (every ordered pair, base seeds 0-2, capped at
# the target's scratch cost), continual (optimal, pessimal, random, scratch; 10 seeds), ablations
# (no warm-up, the base's critic, the copied normaliser: every pair, base seed 0; no rejection:
# optimal, 10 seeds), out_of_sample (optimal on 10 seeds none of whose runs are in the records
# the plan and its prediction are made from: NEW_SEEDS, default 100-109, one job at a time, in
# a store of their own that sees every main run), report; `skills` prints the skill folders later stages need (the scratch
# runs' 0.9 snapshots: every transfer and continual run starts from one) for committing them,
# which .gitignore leaves out:  git add results/study_v2 && git add -f $(bash experiments/study_v2.sh skills)
set -euo pipefail

# Everything runs inside main: bash parses the whole function first, so editing this file
# while a study is running cannot change what the running instance does.
main() {
  cd "$(dirname "$0")/.."
  PY=${PY:-.venv/bin/python}
  SEEDS=${SEEDS:-0,1,2,3,4,5,6,7,8,9}
  EXP="experiment=study_v2 ${EXTRA:-}"
  LAUNCH="hydra/launcher=local hydra.launcher.n_jobs=${JOBS:-2}"
  STORE=$($PY -m skill_builder $EXP --cfg job --resolve | sed -n 's/^store: //p')
  STAGES=${*:-scratch matrix continual ablations report}
  [ "$STAGES" = skills ] || echo "store: $STORE; stages: $STAGES"

  # An ablation store sees the main store's scratch runs and skills (its transfers differ only in
  # the transfer settings, which are in their config hash); the out-of-sample store sees every run.
  side_store() {
    local dir="$STORE/$1" up=${1//[^\/]/}
    up=$(printf '../%.0s' $(seq 0 ${#up}))
    mkdir -p "$dir/runs"
    [ -e "$dir/skills" ] || ln -s "${up}skills" "$dir/skills"
    for run in "$STORE"/runs/${2:-scratch__*}; do
      [ -e "$dir/runs/$(basename "$run")" ] || ln -s "../${up}runs/$(basename "$run")" "$dir/runs/$(basename "$run")"
    done
    echo "$dir"
  }
  ablation_store() { side_store "ablations/$1"; }

  for stage in $STAGES; do
    [ "$stage" = skills ] || echo "== $stage"
    case "$stage" in
      skills)
        $PY - "$STORE" <<'PY'
import json, sys
from pathlib import Path

store = Path(sys.argv[1])
for path in sorted(store.glob("runs/scratch__*/seed*/record.json")):
    name = json.loads(path.read_text()).get("snapshots", {}).get("0.9")
    if name and (store / "skills" / name).is_dir():
        print(store.relative_to(Path.cwd()) / "skills" / name if store.is_relative_to(Path.cwd()) else store / "skills" / name)
PY
        ;;
      scratch)
        $PY -m skill_builder -m $EXP sweep=scratch seed=$SEEDS budget.stop_at=0.95 $LAUNCH ;;
      matrix)
        # transfer seed k clones the seed-k scratch skill (at its 0.9 snapshot)
        $PY -m skill_builder -m $EXP sweep=pairs seed=0,1,2 budget.stop_at=0.95 $LAUNCH
        $PY -m skill_builder $EXP mode=matrix ;;
      continual)
        $PY -m skill_builder -m $EXP mode=continual seed=$SEEDS curriculum=optimal,pessimal,random,scratch jobs=1 $LAUNCH ;;
      ablations)
        for name in warmup=false value_init=base obs_norm=copy,obs_norm_update=continue; do
          dir=$(ablation_store "${name//[=,]/-}")
          # shellcheck disable=SC2046  # one override per comma-separated setting
          $PY -m skill_builder -m $EXP sweep=pairs seed=0 "store=$dir" $(printf "transfer.%s " ${name//,/ }) $LAUNCH
        done
        dir=$(ablation_store rejection-false)
        # every seed of the main optimal runs: only a seed whose run rejected a transfer can differ
        $PY -m skill_builder -m $EXP mode=continual curriculum=optimal seed=$SEEDS jobs=1 "store=$dir" \
          transfer.rejection=false "matrix=$STORE/matrix/expected.csv" $LAUNCH ;;
      out_of_sample)
        dir=$(side_store out_of_sample "*")
        $PY -m skill_builder -m $EXP mode=continual curriculum=optimal seed=${NEW_SEEDS:-100,101,102,103,104,105,106,107,108,109} \
          jobs=1 "store=$dir" "matrix=$STORE/matrix/expected.csv" hydra/launcher=local hydra.launcher.n_jobs=1 ;;
      report)
        $PY -m skill_builder $EXP mode=report ;;
      *)
        echo "unknown stage '$stage'; allowed: scratch, matrix, continual, ablations, out_of_sample, report, skills" >&2; exit 2 ;;
    esac
  done
}

main "$@"; exit
