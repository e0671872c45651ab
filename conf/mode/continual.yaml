defaults:
  - mode_schema

name: continual
