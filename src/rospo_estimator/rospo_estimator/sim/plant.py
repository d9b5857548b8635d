"""The simulator's load one sample at a time, for closed loops: joint commands in, sensors out.

The batch simulator (`platform.py`) plays an operator who knows the load; here the rotors do
what they are told instead: rotor speeds and servo angles reach their commands within the
sample, their true thrust coefficients differ from the platform file's by the scenario's
mismatch, and every sensor has its noise. Nothing here knows the estimator.
"""
import math
from dataclasses import dataclass

import numpy as np

from rospo_estimator.io.bridge_core import turret_force
from rospo_estimator.sim.platform import PlatformSimulator
from rospo_estimator.sim.scenario import Scenario

INITIAL_STATE = (0.0, 0.0, 0.3, 0.0, 0.0, 0.0)    # at rest, yaw 0.3 rad


@dataclass
class SensorSample:
    """Section 1's quantities at one stamp, as the sensors report them."""
    stamp_ns: int
    rotor_speed: list[float]       # rad/s
    servo: list[float]             # rad, platform frame
    yaw: float
    p_c: tuple[float, float]
    v_c: tuple[float, float]
    omega: float
    p_i: list[tuple[float, float]]
    v_i: list[tuple[float, float]]


class Plant:
    """A scenario's load, one sample at a time: joint commands in, sensor samples out. Rotors
    and servos reach their commands within the sample; their true thrust coefficients differ
    from the platform file's by the scenario's mismatch, and every sensor has its noise."""

    def __init__(self, sc: Scenario, state=INITIAL_STATE, noise_seed: int | None = None):
        self.sc = sc
        self.sim = PlatformSimulator(sc)
        self.state = tuple(state)
        self.k = 0
        self.ts = 1.0 / sc.rate_hz
        self.joints = [(0.0, 0.0)] * sc.num_turrets
        self.rng = np.random.default_rng(sc.seed if noise_seed is None else noise_seed)

    @property
    def stamp_ns(self) -> int:
        return int(round(self.k * self.ts * 1e9))

    def applied_forces(self, joints, yaw: float) -> list[tuple[float, float]]:
        return [turret_force(k_true, rotor, servo, 0.0, yaw)
                for k_true, (rotor, servo) in zip(self.sim.thrust_true, joints)]

    def step(self, joints) -> None:
        """Hold these rotor speeds and servo angles over one sample."""
        self.joints = [(float(r), float(s)) for r, s in joints]
        self.state = self.sim.advance(self.state, self.applied_forces(self.joints, self.state[2]), self.ts)
        self.k += 1

    def truth(self) -> dict:
        x, y, yaw, vx, vy, om = self.state
        c, s = math.cos(yaw), math.sin(yaw)
        r = [(c * bx - s * by, s * bx + c * by) for bx, by in self.sim.body]
        gx, gy = self.sim.centroid_body
        z_c = (c * gx - s * gy, s * gx + c * gy)
        return {"t": self.k * self.ts, "p_c": (x, y), "yaw": yaw, "v_c": (vx, vy), "omega": om,
                "p_i": [(x + rx, y + ry) for rx, ry in r],
                "v_i": [(vx - om * ry, vy + om * rx) for rx, ry in r],
                "z_i": [(rx - z_c[0], ry - z_c[1]) for rx, ry in r], "z_c": z_c}

    def sense(self) -> SensorSample:
        nz, rng, tr = self.sc.noise, self.rng, self.truth()

        def noisy(v, sigma):
            return tuple(float(a) for a in np.asarray(v) + rng.normal(0.0, sigma, np.shape(v))) if sigma \
                else tuple(float(a) for a in v)
        rotor = [r * (1.0 + (rng.normal(0.0, nz.rotor_relative) if nz.rotor_relative else 0.0))
                 for r, _ in self.joints]
        servo = [s + (rng.normal(0.0, nz.servo) if nz.servo else 0.0) for _, s in self.joints]
        yaw = tr["yaw"] + (rng.normal(0.0, nz.yaw) if nz.yaw else 0.0)
        return SensorSample(self.stamp_ns, rotor, servo, float(yaw), noisy(tr["p_c"], nz.position),
                            noisy(tr["v_c"], nz.platform_velocity),
                            tr["omega"] + (float(rng.normal(0.0, nz.platform_rate)) if nz.platform_rate else 0.0),
                            [noisy(p, nz.position) for p in tr["p_i"]],
                            [noisy(v, nz.turret_velocity) for v in tr["v_i"]])

    def true_friction(self) -> tuple[float, float, float]:
        return self.sim._friction(*self.state[3:6])
