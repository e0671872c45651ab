#!/usr/bin/env bash
# The default suite's cost in default-preset reach trainings to 0.9, measured side by side:
#   bash tools/suite_cost.sh [REV ...]        (default: HEAD)
# Each REV is cloned from this repository into $WORK/REV (default WORK=/tmp/suite_cost) and
# installed (bash dev.sh install). Then, on an otherwise idle machine: one reach training (on the
# first clone), every clone's `bash dev.sh test` in turn, ROUNDS times (default 2), and one reach
# training again. Machines differ 2-3x in speed and drift within the hour, so only the ratio of
# a suite to the trainings around it is compared. Times go to $WORK/timing.log.
set -euo pipefail
ROOT=$(cd "$(dirname "$0")/.." && pwd)
WORK=${WORK:-/tmp/suite_cost}
ROUNDS=${ROUNDS:-2}
[ $# -gt 0 ] || set -- HEAD
mkdir -p "$WORK"
LOG="$WORK/timing.log"
clones=()
for rev in "$@"; do
  dir="$WORK/$(git -C "$ROOT" rev-parse --short "$rev")"
  if [ ! -d "$dir" ]; then
    git clone -q "$ROOT" "$dir"
    git -C "$dir" checkout -q "$rev"
    (cd "$dir" && bash dev.sh install)
  fi
  clones+=("$dir")
done

seconds() { # command... -> "wall user" seconds of it, its output discarded
  /usr/bin/time -o "$WORK/time.txt" -f "%e %U" "$@" >/dev/null 2>&1 || true
  cat "$WORK/time.txt"
}

succeeded() {  # CLONE FOLDER: the run's record says success (read by the clone's own package)
  (cd "$1" && .venv/bin/python -c "import sys; from skill_builder.store.records import read_record; \
sys.exit(read_record(sys.argv[1]).outcome != 'success')" "$2") 2>/dev/null
}

train() {
  local store="$WORK/reach_store"
  rm -rf "$store"
  read -r wall user < <(cd "${clones[0]}" && seconds .venv/bin/python -m skill_builder mode=train \
    task=reach-v3 logger=disabled "store=$store" "outputs=$WORK/reach_outputs")
  succeeded "${clones[0]}" "$store/runs/scratch__reach-v3/seed0" ||
    { echo "the reach training did not reach 0.9: $store" >&2; exit 1; }
  echo "train $wall $user" | tee -a "$LOG"
}

suite() {
  local dir=$1 out
  out="$WORK/suite_$(basename "$dir").log"
  read -r wall user < <(cd "$dir" && seconds bash -c "bash dev.sh test -p no:cacheprovider > '$out' 2>&1")
  grep -q " passed" "$out" && ! grep -q " failed" "$out" || { echo "suite of $dir failed: $out" >&2; exit 1; }
  echo "suite $(basename "$dir") $wall $user" | tee -a "$LOG"
}

{ date -u; lscpu | grep "Model name"; } | tee "$LOG"
train
for _ in $(seq "$ROUNDS"); do
  for dir in "${clones[@]}"; do suite "$dir"; done
done
train
python3 - "$LOG" <<'EOF'
import sys
rows = [line.split() for line in open(sys.argv[1]) if line.startswith(("train ", "suite "))]
trains = [float(r[1]) for r in rows if r[0] == "train"]
reference = sum(trains) / len(trains)
suites: dict[str, list[float]] = {}
for r in rows:
    if r[0] == "suite":
        suites.setdefault(r[1], []).append(float(r[2]))
print(f"reach training: {reference:.1f} s (mean of {', '.join(f'{t:.1f}' for t in trains)})")
for rev, walls in suites.items():
    mean = sum(walls) / len(walls)
    print(f"suite {rev}: {mean:.0f} s (mean of {', '.join(f'{w:.0f}' for w in walls)}) = {mean / reference:.1f} trainings")
EOF
