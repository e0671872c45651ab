# Meta-World MT10. With `ppo=mt10` (the calibrated preset, as `experiment=paper_mt10` sets it)
# every task reached 0.9 success within 3M env steps in at least 2 of 3 seeds; with
# `ppo=default` only reach, drawer-close, button-press-topdown, window-open and window-close did
# in 2 of 2 within 1M (docs/calibration.md). Median env steps to 0.9 under `ppo=mt10`, seeds 0-2
# (a seed that never reached 0.9 counted as above the steps it ran):
name: mt10
tasks:
  - reach-v3                 # 110k
  - push-v3                  # 534k
  - pick-place-v3            # 1,044k
  - door-open-v3             # 954k
  - drawer-open-v3           # 542k, 2 of 3 seeds (seed 1: success 0.00 at every row to 3M)
  - drawer-close-v3          # 96k
  - button-press-topdown-v3  # 336k
  - peg-insert-side-v3       # 654k
  - window-open-v3           # 124k
  - window-close-v3          # 308k
