# Six MT10 tasks in related pairs (window, drawer) plus reach and button-press-topdown, for the
# second reduced-scale study (experiments/study_v2.sh); each reaches 0.9 from scratch in at
# least 9 of 10 seeds within budget=study (see README, "Study v2").
defaults:
  - task_set_schema

name: study6
tasks:
  - reach-v3
  - button-press-topdown-v3
  - window-open-v3
  - window-close-v3
  - drawer-open-v3
  - drawer-close-v3
