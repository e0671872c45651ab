defaults:
  - curriculum_schema

rule: scratch
