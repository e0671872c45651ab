# The MT10 tasks this PPO preset learns from scratch to 0.9 within budget=study_v2 in at least
# 9 of 10 seeds (docs/results.md, "Study v2"): reach and button-press-topdown (both "move the gripper to
# a point"), window-open and drawer-close. window-close (1 of 3 seeds at 500k, results/study_v2),
# drawer-open (flat at zero success, results/study_v2_probe300k) and door-open (1 of 3 seeds at
# 300k, the others at zero success, results/study_small) did not pass.

name: study4
tasks:
  - reach-v3
  - button-press-topdown-v3
  - window-open-v3
  - drawer-close-v3
