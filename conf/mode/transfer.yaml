defaults:
  - mode_schema

name: transfer
