# Two of the easiest MT10 tasks, for tests.
defaults:
  - task_set_schema

name: pair
tasks:
  - reach-v3
  - drawer-close-v3
