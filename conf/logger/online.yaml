defaults:
  - logger_schema

backend: wandb
mode: online
