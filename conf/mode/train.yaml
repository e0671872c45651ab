defaults:
  - mode_schema

name: train
