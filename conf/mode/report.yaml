defaults:
  - mode_schema

name: report
