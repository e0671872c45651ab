# The MT10 tasks this PPO preset learns from scratch to 0.9 within budget=study_v2 in at least
# 9 of 10 seeds (README, "Study v2"): two related pairs (window-open / window-close; reach /
# button-press-topdown, both "move the gripper to a point") and drawer-close. drawer-open and
# door-open stall at zero success (results/study_v2_probe300k, results/study_small).
defaults:
  - task_set_schema

name: study5
tasks:
  - reach-v3
  - button-press-topdown-v3
  - window-open-v3
  - window-close-v3
  - drawer-close-v3
