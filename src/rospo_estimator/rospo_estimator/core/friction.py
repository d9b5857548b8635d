"""The smooth sign used for Coulomb friction by the fits and the control law.

The simulator shares none of it: its friction laws are its own (sim/friction_laws.py).
"""
import math

RATE_EPS = 0.05    # rad/s: below this the Coulomb torque fades out
SPEED_EPS = 0.02   # m/s: below this the Coulomb force fades out


def smooth_sign(value: float, eps: float) -> float:
    return math.tanh(value / eps)


def slow_weight(slow_share: float, full_share: float) -> float:
    """The weight of a fit's row whose window spent `slow_share` of its time slower than a few
    times the smooth sign's width: 1 - slow_share / full_share, at least 0. There the friction
    of real surfaces (sticking, breakaway, a sign that is not smooth) is what no smooth law
    describes, and such rows held most of what a fit could not explain (a Stribeck load that
    crept for 15 s took J's std from 0.7 % to 12 %)."""
    if slow_share <= 0.0:
        return 1.0
    return max(0.0, 1.0 - slow_share / full_share)
