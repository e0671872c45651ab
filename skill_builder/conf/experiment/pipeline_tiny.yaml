# @package _global_
# The whole pipeline at a tiny budget, for checking a launcher end to end
# (experiments/pipeline_check.sh runs it on the local and the Slurm launcher and diffs the
# stores): two tasks, tiny nets, a threshold of 0.5 that tiny runs can reach, one base seed.
defaults:
  - override /task_set: pair
  - override /budget: tiny
  - override /ppo: tiny
  - override /curriculum: optimal
  - override /logger: disabled

store: ${outputs}/pipeline_tiny
matrix_seeds: [0]
matrix_schedule: full  # the schedule its runs were measured with (the default is auto)
budget:
  threshold: 0.5
  success_window: 2
  max_steps: 8000
  frontier: [0.5, 0.95]
transfer:
  warmup_steps: 1000
  warmup_max_epochs: 30
  allow_failed_base: true
evaluation:
  episodes: 2
