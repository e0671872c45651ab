"""skill-builder: continual learning of Meta-World skills by transferring skill parameters."""

# 0.2.0: transfers keep their own random streams and warm up on raw last observations
# (docs/operations.md, Robustness); every run record names the version that made it.
# 0.3.0: a continual run races for the optimal rule by default (matrix_schedule=auto) on two
# matrix seeds, and its summary.json is written by store/summary.py; runs are as in 0.2.0
__version__ = "0.3.0"
