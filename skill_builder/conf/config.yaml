# skill-builder: every path comes from here, never from the working directory.
defaults:
  - config_schema
  - mode: continual
  - task_set: demo
  - ppo: default
  - budget: demo
  - logger: offline
  - curriculum: optimal
  - _self_
  - sweep: null
  - experiment: null
  - override hydra/help: skill_builder

# parallel processes for the scratch and transfer runs a missing matrix needs (one per core)
jobs: 2

hydra:
  job:
    chdir: false
  run:
    dir: ${outputs}/runs/${mode.name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: ${outputs}/multirun/${mode.name}/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  # a single run's config is validated before Hydra creates its output folder
  callbacks:
    validate:
      _target_: skill_builder.validate.ValidateBeforeWriting
