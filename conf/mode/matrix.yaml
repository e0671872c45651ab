defaults:
  - mode_schema

name: matrix
