"""The estimator core: plain Python, no ROS. One module per stage or building block.

Its per-sample modules also run compiled by mypyc, bitwise equal; see native.py."""
from rospo_estimator.core import native as _native

PYTHON_REASON = _native.select()       # None: the compiled modules run
COMPILED = PYTHON_REASON is None
