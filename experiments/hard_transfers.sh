#!/usr/bin/env bash
# A first look at transfers between MT10 tasks outside study v2's easy four, under ppo=mt10
# (docs/cluster.md): four transfers from the calibration's seed-2 skills of peg-insert-side and
# window-close, capped at the target's scratch cost, in a store of their own that holds the
# calibration's scratch records (the targets' costs and rejection references).
#   bash experiments/hard_transfers.sh [STORE]      # default results/hard_transfers; resumable
# A transfer already recorded is not run again. A fresh clone has the calibration's records but
# not its skills (.gitignore): a base run is then trained again (force=true) before a missing
# transfer, and may differ run for run on another CPU type.
set -euo pipefail

finished() {  # FOLDER: its run's record says it finished (store.records.status)
  $PY -c "import sys; from skill_builder.store.records import status; sys.exit(status(sys.argv[1]) != 'finished')" "$1"
}

main() {
  cd "$(dirname "$0")/.."
  PY=${PY:-.venv/bin/python}
  STORE=${1:-results/hard_transfers}
  ARGS="seed=2 ppo=mt10 budget=calibrate transfer.cap=scratch task_set=mt10 logger=disabled store=$STORE"
  mkdir -p "$STORE/runs"
  for run in results/calibration/rollout10k/runs/scratch__*; do
    [ -e "$STORE/runs/$(basename "$run")" ] || cp -r "$run" "$STORE/runs/"
  done
  find "$STORE/runs" -name ppo.csv -delete
  for pair in peg-insert-side-v3:pick-place-v3 peg-insert-side-v3:push-v3 \
    window-close-v3:window-open-v3 window-close-v3:door-open-v3; do
    base=${pair%%:*} target=${pair##*:}
    finished "$STORE/runs/${base}__${target}/seed2" && continue  # measured already
    if ! ls "$STORE/skills/${base}__from-scratch__s2__"* >/dev/null 2>&1; then
      $PY -m skill_builder mode=train task="$base" force=true $ARGS
    fi
    $PY -m skill_builder mode=transfer base="$base" target="$target" $ARGS
  done
}

main "$@"
