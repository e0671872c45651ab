defaults:
  - mode_schema

name: plan
