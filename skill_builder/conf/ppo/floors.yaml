# std_floor plus a floor on the observation normaliser's std (0.1, raw observations lie in
# [-1, 1]): the features that measure a task's progress (a drawer's handle, a door's hinge) never
# move under the early policy, so with the stock epsilon (1e-8) the first millimetre of movement
# reaches the +/-10 clip and "moved a little" looks like "done" (experiments/diagnose_env.py at commit 3f123c3).

log_std_min: -0.6931471805599453  # ln 0.5
log_std_max: 0.4054651081081644  # ln 1.5
obs_norm_epsilon: 0.01
