# @package _global_
# The paper's full-scale MT10 study (12M steps per run, rejection 1.2M behind); for a Slurm
# cluster: see experiments/paper_mt10.sh.
defaults:
  - override /task_set: mt10
  - override /budget: paper
  - override /ppo: mt10  # the calibrated preset: learns all ten tasks (docs/calibration.md)

store: ${sb_root:}/results/paper_mt10
matrix_seeds: [0, 1, 2]
matrix_schedule: full  # the paper's full matrix (matrix_schedule=race: only what the optimal tree needs)
transfer:
  cap: scratch  # an edge dearer than learning the target from scratch stops there
  cap_factor: 1.0
  rejection_rule: paper  # the paper's rule; `expected` (the default) is cheaper on the replayed curves
logger:
  group: paper_mt10
evaluation:
  episodes: 50
race:
  first_rung: 600000  # with matrix_schedule=race: 5% of the budget, as 25k is of study v2's 500k
