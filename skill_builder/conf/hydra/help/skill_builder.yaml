app_name: skill-builder
header: |
  skill-builder: continual learning of Meta-World skills by transferring skill parameters.

  python -m skill_builder [mode=MODE] [GROUP=OPTION ...] [KEY=VALUE ...]
  python -m skill_builder -m ...   (multirun: Hydra sweeps, launchers)
footer: |
  Modes:
    continual (default)  learn every task along curriculum=optimal|pessimal|random|random_informed|scratch
    train                task=TASK from scratch (no task: every task of the task set)
    transfer             base=TASK target=TASK, with value warm-up and rejection
    matrix               the C and A matrices of store=PATH
    plan                 curriculum.json from matrix=PATH.csv (or the store)
    report               every figure and the summary table of store=PATH
  Sweeps: -m sweep=scratch | sweep=pairs | sweep=bases target=T | sweep=targets base=B
  Launchers: hydra/launcher=local (joblib) | slurm | slurm_local (submitit)

  Show the composed config: --cfg job.  Full traceback on errors: HYDRA_FULL_ERROR=1.
template: |
  ${hydra.help.header}
  == Config groups ==
  $APP_CONFIG_GROUPS
  ${hydra.help.footer}
