#!/usr/bin/env bash
# Does the matrix predict what the continual learner pays? The demo's continual learner (optimal
# curriculum, demo tasks and budget) for seeds 0-4, planned on a matrix with 3 base seeds per
# edge (matrix_seeds=[0,1,2], the full matrix), then each seed's actual / predicted total.
# Resumable: rerun the same command. SEED_STORE=PATH copies the scratch runs (and their skills)
# of another store with the same settings first, so they are not trained again.
#   bash experiments/demo_prediction.sh            (EXTRA="key=value ..." adds overrides)
set -euo pipefail
cd "$(dirname "$0")/.."
export PY=${PY:-.venv/bin/python}
STORE=${STORE:-outputs/demo_prediction/store}
mkdir -p "$STORE/runs" "$STORE/skills"
if [ -n "${SEED_STORE:-}" ]; then
  for run in "$SEED_STORE"/runs/scratch__*; do
    [ -e "$STORE/runs/$(basename "$run")" ] || cp -r "$run" "$STORE/runs/"
  done
  for skill in "$SEED_STORE"/skills/*__from-scratch__*; do  # a store without skills has none to copy
    [ ! -e "$skill" ] || [ -e "$STORE/skills/$(basename "$skill")" ] || cp -r "$skill" "$STORE/skills/"
  done
fi
# experiments/stages.sh with the demo's own curriculum (RULES empty): the matrix first (jobs
# processes, inside the first continual run), then the other four continual runs two at a time
export RULES=
# the schedule and seeds its committed runs were made with (the defaults are now auto and [0, 1])
EXTRA="matrix_schedule=full matrix_seeds=[0,1,2] ${EXTRA:-}"
EXP="store=$STORE logger=disabled $EXTRA" SEEDS=0 CONTINUAL_JOBS=${JOBS:-2} LAUNCH= \
  bash experiments/stages.sh continual
EXP="store=$STORE logger=disabled $EXTRA" SEEDS=1,2,3,4 CONTINUAL_JOBS=1 \
  LAUNCH="hydra/launcher=local hydra.launcher.n_jobs=${JOBS:-2}" bash experiments/stages.sh continual
EXP="store=$STORE logger=disabled" bash experiments/stages.sh report > /dev/null
$PY - "$STORE" <<'EOF'
import sys
from pathlib import Path

from skill_builder.store.layout import continual_dirs
from skill_builder.store.summary import read_summary

ratios = []
for folder in continual_dirs(Path(sys.argv[1]), "optimal"):
    t = read_summary(folder).totals
    ratios.append(t.env_steps / t.predicted)
    print(f"{path.parent.name}: actual {t['env_steps']:,} predicted {t['predicted']:,.0f} "
          f"actual/predicted {ratios[-1]:.2f} rejections {t['rejections']} failed attempts {t['failed_attempts']}")
print(f"mean actual/predicted over {len(ratios)} seeds: {sum(ratios) / len(ratios):.2f}")
EOF
