defaults:
  - curriculum_schema

rule: pessimal
