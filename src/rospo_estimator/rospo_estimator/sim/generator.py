"""A seeded, randomized family of experiments: the data the estimator is judged on.

Each member draws its team (3-12 robots on any contact geometry), load (1-50 kg, a matching
inertia, CoM up to 35 cm from the contact centroid), rate (50-500 Hz), graph (path, ring, star,
random connected), operator style, friction law and noise level from its seed alone, so that
`scenario(seed)` is the same experiment on every machine.
"""
import math
import random

from rospo_estimator.sim.friction_laws import FrictionLaw
from rospo_estimator.sim.scenario import OPERATOR_STYLES, THRUST_COEFFICIENT, Friction, Noise, Operator, Scenario

RATES_HZ = (50.0, 100.0, 200.0, 250.0, 500.0)
GRAPH_KINDS = ("path", "ring", "star", "random")
FRICTION_CLASSES = ("none", "viscous", "viscous_coulomb", "stribeck", "hard_coulomb")
NOISE_CLASSES = ("none", "lab", "heavy")


def graph_edges(kind: str, n: int, rng: random.Random) -> tuple[tuple[int, int], ...]:
    """Edges of a connected graph on agents 1..n, in a random labelling."""
    order = list(range(1, n + 1))
    rng.shuffle(order)
    if kind == "path":
        pairs = list(zip(order, order[1:]))
    elif kind == "ring":
        pairs = list(zip(order, order[1:] + order[:1])) if n > 2 else list(zip(order, order[1:]))
    elif kind == "star":
        pairs = [(order[0], j) for j in order[1:]]
    elif kind == "random":
        pairs = [(order[rng.randrange(k)], order[k]) for k in range(1, n)]      # a random tree ...
        extra = rng.randint(0, n)                                             # ... and some chords
        for _ in range(extra):
            a, b = rng.sample(order, 2)
            pairs.append((a, b))
    else:
        raise ValueError(f"graph kind must be one of {GRAPH_KINDS}, got {kind!r}")
    seen = set()
    out = []
    for a, b in pairs:
        key = (min(a, b), max(a, b))
        if key not in seen:
            seen.add(key)
            out.append(key)
    return tuple(sorted(out))


def _geometry(n: int, rng: random.Random) -> tuple[list[tuple[float, float]], float]:
    """Contact points around a load of random size and shape, as (x, y) about their centroid."""
    size = rng.uniform(0.25, 0.8)                     # m, typical contact radius
    angles = sorted(rng.uniform(0, 2 * math.pi) for _ in range(n))
    # Keep the points spread: no two closer than a fraction of an even spacing.
    angles = [a * 0.5 + 0.5 * (2 * math.pi * k / n + angles[0]) for k, a in enumerate(angles)]
    points = [(size * rng.uniform(0.6, 1.2) * math.cos(a), size * rng.uniform(0.6, 1.2) * math.sin(a)) for a in angles]
    cx, cy = sum(p[0] for p in points) / n, sum(p[1] for p in points) / n
    return [(x - cx, y - cy) for x, y in points], size


def _friction(kind: str, mass: float, inertia: float, rng: random.Random) -> Friction:
    if kind == "none":
        return Friction()
    beta = mass * rng.uniform(0.05, 0.4)            # N s/m
    fc = mass * rng.uniform(0.03, 0.15)             # N
    b_rot = inertia * rng.uniform(0.1, 0.5)         # N m s
    tc = inertia * rng.uniform(0.02, 0.1)           # N m
    if kind == "viscous":
        return Friction(FrictionLaw("viscous", viscous=beta), FrictionLaw("viscous", viscous=b_rot))
    if kind == "viscous_coulomb":
        return Friction(FrictionLaw("viscous_coulomb", viscous=beta, coulomb=fc, sign_width=0.01),
                        FrictionLaw("viscous_coulomb", viscous=b_rot, coulomb=tc, sign_width=0.02))
    if kind == "stribeck":
        return Friction(FrictionLaw("stribeck", viscous=beta, coulomb=fc, breakaway=fc * rng.uniform(1.3, 2.0),
                                    stribeck_speed=rng.uniform(0.01, 0.05), sign_width=0.002),
                        FrictionLaw("stribeck", viscous=b_rot, coulomb=tc, breakaway=tc * rng.uniform(1.3, 2.0),
                                    stribeck_speed=rng.uniform(0.02, 0.1), sign_width=0.005))
    if kind == "hard_coulomb":
        return Friction(FrictionLaw("hard_coulomb", viscous=beta, coulomb=fc, sign_width=0.001),
                        FrictionLaw("hard_coulomb", viscous=b_rot, coulomb=tc, sign_width=0.002))
    raise ValueError(f"friction class must be one of {FRICTION_CLASSES}, got {kind!r}")


def _noise(kind: str, rng: random.Random) -> Noise:
    if kind == "none":
        return Noise()
    if kind == "lab":       # a motion-capture lab: 2-5 mm/s, rotors 0.5-1 %, servos 0.2-0.5 deg
        v = rng.uniform(0.002, 0.005)
        return Noise(position=0.0005, yaw=0.002, platform_velocity=v, platform_rate=0.01, turret_velocity=v,
                     rotor_relative=rng.uniform(0.005, 0.01), servo=math.radians(rng.uniform(0.2, 0.5)),
                     thrust_mismatch=0.005)
    if kind == "heavy":     # poor tracking, cheap ESC telemetry, sloppy servos
        v = rng.uniform(0.01, 0.02)
        return Noise(position=0.002, yaw=0.005, platform_velocity=v, platform_rate=0.03, turret_velocity=v,
                     rotor_relative=rng.uniform(0.02, 0.03), servo=math.radians(rng.uniform(1.0, 2.0)),
                     thrust_mismatch=0.02)
    raise ValueError(f"noise class must be one of {NOISE_CLASSES}, got {kind!r}")


def scenario(seed: int, noise: str | None = None, friction: str | None = None, duration: float = 90.0,
             **fixed) -> Scenario:
    """Family member `seed`; noise and friction classes drawn from the seed unless given.
    `fixed` overrides fields of the result (for example rate_hz) after the draw."""
    rng = random.Random(seed)
    n = rng.randint(3, 12)
    points, size = _geometry(n, rng)
    offset = 0.35 * math.sqrt(rng.random())          # CoM offset, uniform over a 35 cm disc
    heading = rng.uniform(0, 2 * math.pi)
    com = (offset * math.cos(heading), offset * math.sin(heading))    # p_C - p_G
    mass = math.exp(rng.uniform(math.log(1.0), math.log(50.0)))
    # Inertia about the CoM: a plate of the contacts' size, give or take, plus nothing else.
    inertia = mass * (size * rng.uniform(0.45, 0.8)) ** 2
    rate = rng.choice(RATES_HZ)
    kind = rng.choice(GRAPH_KINDS)
    edges = graph_edges(kind, n, rng)
    # Drawn even when given, so that the same seed is the same load under any noise or friction.
    drawn_noise, drawn_friction = rng.choice(NOISE_CLASSES), rng.choice(FRICTION_CLASSES)
    noise, friction = noise or drawn_noise, friction or drawn_friction
    style = rng.choice(OPERATOR_STYLES)
    op = Operator(style=style, spin_until=rng.uniform(20.0, 35.0), speed=rng.uniform(0.1, 0.3),
                  rate=rng.uniform(0.5, 1.2), internal=mass * rng.uniform(0.0, 0.5) if rng.random() < 0.5 else 0.0,
                  seed=seed)
    sc = Scenario(
        name=f"gen_{seed}", mass=mass, inertia=inertia,
        turret_positions=tuple((x - com[0], y - com[1]) for x, y in points), edges=edges,
        thrust_coefficient=THRUST_COEFFICIENT, duration=duration, rate_hz=rate,
        friction=_friction(friction, mass, inertia, rng), noise=_noise(noise, rng), operator=op,
        seed=seed, noise_class=noise, graph_kind=kind)
    return sc.with_(**fixed) if fixed else sc


def family(count: int, first_seed: int = 1000, **kwargs) -> list[Scenario]:
    return [scenario(first_seed + k, **kwargs) for k in range(count)]


def by_name(name: str, noise: str | None = None, friction: str | None = None):
    """A bundled scenario (rospo_ideal, rospo_noisy, rospo_payload) or gen_SEED, a family member."""
    from rospo_estimator.sim.scenario import SCENARIOS
    if name in SCENARIOS:
        return SCENARIOS[name]
    if name.startswith("gen_") and name[4:].isdigit():
        return scenario(int(name[4:]), noise=noise or None, friction=friction or None)
    raise ValueError(f"unknown scenario {name!r}; known: {', '.join(SCENARIOS)}, or gen_SEED "
                     f"(a member of the randomized family)")
