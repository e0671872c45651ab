defaults:
  - curriculum_schema

rule: optimal
