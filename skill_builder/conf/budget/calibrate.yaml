# PPO calibration (tools/calibrate_ppo.py): up to 3M env steps per scratch run, reached
# in rungs (pause_at 300k, 1M, 3M) so that a run stopped at a rung goes on from its checkpoint.

name: calibrate
threshold: 0.9
max_steps: 3000000
success_window: 40
rejection_offset: 300000
checkpoint_every: 100000
