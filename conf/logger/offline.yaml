# wandb in offline mode: works without network; upload later with `wandb sync`.
defaults:
  - logger_schema

backend: wandb
mode: offline
