# The preset the PPO calibration chose for MT10 (docs/calibration.md, results/calibration/):
# `rollout10k`'s 10,000-step rollouts, unchanged. With it every MT10 task reached 0.9 success
# within 3M env steps in at least 2 of 3 seeds (drawer-open 2 of 3, the other nine 3 of 3;
# median steps to 0.9 from 96k on drawer-close to 1.04M on pick-place). On the easy tasks it is
# slower than `default` (reach 110k against 71k), so the demo and study v2 keep `default`.

defaults:
  - rollout10k
  - _self_
