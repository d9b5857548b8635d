"""Scenarios: a load, its contacts and graph, its friction, the operator's excitation, the sensors.

The ROSPO platform of the thesis (ideal, as a motion-capture lab sees it, with a payload) is one
member of the randomized family in `generator.py`; the estimator is judged on that family.
"""
import math
from dataclasses import dataclass, field, replace

from rospo_estimator.sim.friction_laws import NO_FRICTION, FrictionLaw

HZ_TO_RAD_S = 2.0 * math.pi
THESIS_THRUST_COEFFICIENT_HZ = 6.5e-4                       # N / Hz^2 (thesis section 3.4.3)
THRUST_COEFFICIENT = THESIS_THRUST_COEFFICIENT_HZ / HZ_TO_RAD_S ** 2   # N / (rad/s)^2
OPERATOR_STYLES = ("spin_wobble", "piecewise", "chirp")


@dataclass(frozen=True)
class Friction:
    translation: FrictionLaw = NO_FRICTION     # on the CoM speed, N (per m/s for viscous)
    rotation: FrictionLaw = NO_FRICTION        # on omega, N m (per rad/s for viscous)

    @property
    def label(self) -> str:
        return self.translation.law if self.translation.law == self.rotation.law else \
            f"{self.translation.law}/{self.rotation.law}"


@dataclass(frozen=True)
class Noise:
    position: float = 0.0         # m, motion capture, every marker
    yaw: float = 0.0              # rad, platform yaw
    platform_velocity: float = 0.0   # m/s, platform twist linear
    platform_rate: float = 0.0       # rad/s, platform twist angular
    turret_velocity: float = 0.0     # m/s, contact-point twist (noisier: turret markers only)
    rotor_relative: float = 0.0      # fraction of the rotor speed
    servo: float = 0.0               # rad
    # Each rotor's true thrust coefficient differs from the platform file's by this fraction
    # (one draw per turret and run): a calibration error, which no estimator can see.
    thrust_mismatch: float = 0.0


@dataclass(frozen=True)
class Operator:
    """How the load is excited: a twist reference tracked with the true parameters."""
    style: str = "spin_wobble"
    spin_until: float = 30.0      # omega keeps one sign until then (the lengths need it)
    speed: float = 0.25           # m/s, amplitude of the CoM velocity reference
    rate: float = 0.8             # rad/s, amplitude of the rate reference
    internal: float = 0.0         # N: internal (squeeze) forces, cancelling in net force and torque
    seed: int = 0

    def __post_init__(self):
        if self.style not in OPERATOR_STYLES:
            raise ValueError(f"operator style must be one of {OPERATOR_STYLES}, got {self.style!r}")


@dataclass(frozen=True)
class Scenario:
    name: str
    mass: float
    inertia: float
    # Contact points in the body frame, relative to the CoM, m.
    turret_positions: tuple[tuple[float, float], ...]
    edges: tuple[tuple[int, int], ...]
    thrust_coefficient: float = THRUST_COEFFICIENT
    duration: float = 90.0
    rate_hz: float = 100.0
    friction: Friction = field(default_factory=Friction)
    noise: Noise = field(default_factory=Noise)
    operator: Operator = field(default_factory=Operator)
    seed: int = 1
    # Labels of the family member this is (for reports): noise class, graph kind.
    noise_class: str = "none"
    graph_kind: str = "path"
    # Robots that reach the load late: (turret, from 1, time s). Until then that turret pushes
    # nothing, and the operator's wrench is shared among the others (a robot added mid-run).
    arrivals: tuple[tuple[int, float], ...] = ()

    @property
    def num_turrets(self) -> int:
        return len(self.turret_positions)

    @property
    def com_offset(self) -> float:
        """|z_C|: distance from the contact centroid to the CoM, m."""
        n = self.num_turrets
        return math.hypot(sum(p[0] for p in self.turret_positions) / n, sum(p[1] for p in self.turret_positions) / n)

    def with_(self, **changes) -> "Scenario":
        return replace(self, **changes)


def _polar(radius_cm: float, angle_deg: float) -> tuple[float, float]:
    a = math.radians(angle_deg)
    return (radius_cm / 100.0 * math.cos(a), radius_cm / 100.0 * math.sin(a))


# Table 3.1: turrets 42, 39, 41, 41 cm from the CoM, 5.35 kg, 0.6156 kg m^2; path graph of fig. 3.3.
ROSPO_TURRETS = (_polar(42, 40), _polar(39, 135), _polar(41, 222), _polar(41, 318))
ROSPO_EDGES = ((1, 2), (2, 3), (3, 4))

ROSPO_IDEAL = Scenario(name="rospo_ideal", mass=5.35, inertia=0.6156,
                       turret_positions=ROSPO_TURRETS, edges=ROSPO_EDGES)

MOCAP_LAB_NOISE = Noise(position=0.0005, yaw=0.002, platform_velocity=0.005, platform_rate=0.01,
                        turret_velocity=0.005, rotor_relative=0.01, servo=0.0087, thrust_mismatch=0.005)
# Wheels: viscous plus a large Coulomb part with a breakaway peak (thesis ch. 3 and 5).
WHEEL_FRICTION = Friction(
    translation=FrictionLaw("stribeck", viscous=1.5, coulomb=0.4, breakaway=0.6, stribeck_speed=0.03,
                            sign_width=0.002),
    rotation=FrictionLaw("stribeck", viscous=0.22, coulomb=0.03, breakaway=0.045, stribeck_speed=0.05,
                         sign_width=0.005))

ROSPO_NOISY = ROSPO_IDEAL.with_(name="rospo_noisy", noise=MOCAP_LAB_NOISE, friction=WHEEL_FRICTION,
                                noise_class="lab")

# ROSPO carrying an off-centre payload: the CoM sits 9 cm from the contact centroid (instead
# of about 1 cm), so that z_C is worth estimating; mass and inertia as the platform plus 1.2 kg.
_SHIFT = (0.075, -0.05)
ROSPO_PAYLOAD = ROSPO_NOISY.with_(
    name="rospo_payload", mass=6.55, inertia=0.6156 + 1.2 * (0.075 ** 2 + 0.05 ** 2) + 0.004,
    turret_positions=tuple((x + _SHIFT[0], y + _SHIFT[1]) for x, y in ROSPO_TURRETS), seed=2)

SCENARIOS = {s.name: s for s in (ROSPO_IDEAL, ROSPO_NOISY, ROSPO_PAYLOAD)}


def ring_scenario(n: int, seed: int = 1, duration: float = 20.0) -> Scenario:
    """n turrets around a ROSPO-sized load, talking over a ring (every robot of degree 2)."""
    import random
    rng = random.Random(seed)
    positions = tuple(_polar(40 + rng.uniform(-3, 3), 360.0 * k / n + rng.uniform(-5, 5) * 4 / n) for k in range(n))
    edges = tuple((k, k % n + 1) for k in range(1, n + 1))
    return ROSPO_NOISY.with_(name=f"ring_{n}", turret_positions=positions, edges=edges, duration=duration,
                             seed=seed, graph_kind="ring")
