defaults:
  - logger_schema

backend: none
mode: disabled
