"""Planar vector helpers on (x, y) tuples: cheaper than numpy for two components."""
import math

Vec = tuple[float, float]


def perp(a: Vec) -> Vec:
    """Q a, the vector turned a quarter turn counter-clockwise."""
    return (-a[1], a[0])


def cross(a: Vec, b: Vec) -> float:
    """Planar cross product a x b = (Q a) . b."""
    return a[0] * b[1] - a[1] * b[0]


def rotate(a: Vec, angle: float) -> Vec:
    c = math.cos(angle)
    s = math.sin(angle)
    return (c * a[0] - s * a[1], s * a[0] + c * a[1])


def velocity_at(v_a: Vec, omega: float, r: Vec) -> Vec:
    """The velocity of the body point r from point a, given a's: v_a - omega Q r (stage 10)."""
    return (v_a[0] + omega * r[1], v_a[1] - omega * r[0])


def is_finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)
