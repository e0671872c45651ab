"""skill-builder: continual learning of Meta-World skills by transferring skill parameters."""

# 0.2.0: transfers keep their own random streams and warm up on raw last observations
# (docs/operations.md, Robustness); every run record names the version that made it
__version__ = "0.2.0"
