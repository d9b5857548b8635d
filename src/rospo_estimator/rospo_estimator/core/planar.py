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


def is_finite(*values: float) -> bool:
    return all(math.isfinite(v) for v in values)
