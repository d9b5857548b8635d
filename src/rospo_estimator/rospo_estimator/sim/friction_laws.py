"""The simulator's own friction laws: written apart from the estimator's model, on purpose.

The estimator fits viscous plus smoothed-Coulomb terms. A platform simulated with exactly those
terms would fit them exactly (an inverse crime), so the laws here are other functions: a
saturated-linear ("hard") sign, and a Stribeck curve whose breakaway force exceeds the sliding
one, which the estimator does not model at all.
"""
import math
from dataclasses import dataclass

LAWS = ("none", "viscous", "viscous_coulomb", "stribeck", "hard_coulomb")


@dataclass(frozen=True)
class FrictionLaw:
    """One degree of freedom's friction: force (or torque) opposing a speed (or rate)."""
    law: str = "none"
    viscous: float = 0.0        # per unit speed
    coulomb: float = 0.0        # sliding level
    breakaway: float = 0.0      # Stribeck: level at zero speed (>= coulomb)
    stribeck_speed: float = 0.02
    sign_width: float = 0.0     # speed over which the sign ramps from -1 to 1

    def __post_init__(self):
        if self.law not in LAWS:
            raise ValueError(f"friction law must be one of {LAWS}, got {self.law!r}")

    def resist(self, speed: float) -> float:
        """Friction opposing `speed` (a signed scalar), as a positive-along-speed magnitude."""
        law = self.law
        if law == "none":
            return 0.0
        out = self.viscous * speed
        if law == "viscous":
            return out
        width = self.sign_width or 1e-3
        ramp = max(-1.0, min(1.0, speed / width))          # saturated linear, not tanh
        if law == "stribeck":
            level = self.coulomb + (self.breakaway - self.coulomb) * math.exp(-(speed / self.stribeck_speed) ** 2)
            return out + level * ramp
        if law == "viscous_coulomb":
            # An algebraic sigmoid with a wider ramp than the hard sign: smooth, but not the
            # estimator's tanh either.
            w = self.sign_width or 0.01
            return out + self.coulomb * speed / math.sqrt(speed * speed + w * w)
        return out + self.coulomb * ramp                   # hard_coulomb


NO_FRICTION = FrictionLaw()
