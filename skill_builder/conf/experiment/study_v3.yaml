# @package _global_
# Study v3: the method on all of MT10 (docs/study_v3.md, its protocol; experiments/study_v3.sh).
# The calibration's budget as it is (threshold 0.9, 3M per run, rejection offset 300k = 10%,
# checkpoints every 100k), so its scratch records share the config hash; the matrix raced on
# seed 3, each target's first rung at 10% of its scratch cost; transfers capped at scratch.
defaults:
  - override /task_set: mt10
  - override /budget: calibrate
  - override /ppo: mt10
  - override /curriculum: optimal

store: ${sb_root:}/results/study_v3
matrix_seeds: [3, 4, 0, 1, 2]  # seed 3 raced first; the extra seeds from 4, then 0-2 where a base skill exists
matrix_schedule: race
transfer:
  cap: scratch
  cap_factor: 1.0
race:
  first_rung_share: 0.1
  extra_seeds: posterior
  extra_steps: 5000000
evaluation:
  episodes: 50
logger:
  group: study_v3
