# @package _global_
# Reduced-scale MT10 study on one 2-core machine (see experiments/study_small.sh).
defaults:
  - override /task_set: study5
  - override /budget: study
  - override /ppo: default

store: ${sb_root:}/results/study_small
matrix_seeds: [0, 1, 2]  # its scratch seeds (the default is 2); its continual runs plan on a matrix file
matrix_schedule: full
logger:
  group: study_small
evaluation:
  episodes: 20
