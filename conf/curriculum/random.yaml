defaults:
  - curriculum_schema

rule: random
