"""The smooth sign used for Coulomb friction by the fits and the control law.

The simulator shares none of it: its friction laws are its own (sim/friction_laws.py).
"""
import math

RATE_EPS = 0.05    # rad/s: below this the Coulomb torque fades out
SPEED_EPS = 0.02   # m/s: below this the Coulomb force fades out


def smooth_sign(value: float, eps: float) -> float:
    return math.tanh(value / eps)
