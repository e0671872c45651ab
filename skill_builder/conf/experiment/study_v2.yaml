# @package _global_
# The second reduced-scale study on one 2-core machine (see experiments/study_v2.sh): four
# related tasks, 10 scratch seeds, a matrix with 3 base seeds per edge under the expected-cost
# model, transfers capped at the target's scratch cost, continual runs of every rule.
defaults:
  - override /task_set: study4
  - override /budget: study_v2
  - override /ppo: default
  - override /curriculum: optimal

store: ${sb_root:}/results/study_v2
matrix_seeds: [0, 1, 2]
matrix_schedule: full  # the schedule its runs were measured with (the default is auto)
transfer:
  cap: scratch
  cap_factor: 1.0
  rejection_rule: paper  # the rule its records were made with (the default is now `expected`)
logger:
  group: study_v2
evaluation:
  episodes: 20
