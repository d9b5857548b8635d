"""Stages 1-4 and 6 on one edge, against a rigid body spinning with a known rate."""
import math

import pytest

from rigid import spin
from rospo_estimator.core.edge import EdgeEstimator

TS = 0.01
POINTS = [(0.32, 0.27), (-0.28, 0.28)]
TRUE_LENGTH = math.dist(*POINTS)


def make_edge():
    return EdgeEstimator(TS, math.sqrt(0.002), 1.0, 50, 30.0, 0.002, 200)


def relative(v):
    return (v[0][0] - v[1][0], v[0][1] - v[1][1])


def test_relative_velocity_norm_is_rate_times_distance():
    for _, _, omega, v, r in spin(POINTS, lambda t: 0.7 + 0.2 * math.sin(t), TS, 300):
        zdot = relative(v)
        z = (r[0][0] - r[1][0], r[0][1] - r[1][1])
        assert math.hypot(*zdot) == pytest.approx(abs(omega) * math.hypot(*z), rel=1e-12)


def test_length_and_position_converge_and_survive_sign_changes():
    edge = make_edge()
    rate = lambda t: 0.9 if t < 20 else 0.9 * math.cos(0.6 * (t - 20))  # noqa: E731
    worst_after_flip = 0.0
    for k, _, omega, v, r in spin(POINTS, rate, TS, 6000):
        edge.step(relative(v))
        if k * TS > 25 and edge.position is not None:
            z = (r[0][0] - r[1][0], r[0][1] - r[1][1])
            # Stages 2-6 describe the sample just consumed.
            worst_after_flip = max(worst_after_flip, math.dist(edge.position, z))
    assert edge.settled
    assert abs(edge.length) == pytest.approx(TRUE_LENGTH, abs=1e-4)
    assert worst_after_flip < 2e-3, "z_ij went wrong after omega changed sign"


def test_signed_length_follows_the_sign_of_omega():
    edge = make_edge()
    rate = lambda t: 0.8 if t < 15 else -0.8  # noqa: E731
    signs = {}
    for k, _, omega, v, _ in spin(POINTS, rate, TS, 2500):
        edge.step(relative(v))
        signs[k] = edge.signed_length
    assert signs[1400] == pytest.approx(-TRUE_LENGTH, abs=1e-3)      # d_ij = -sign(omega) |z_ij|
    assert signs[2400] == pytest.approx(+TRUE_LENGTH, abs=1e-3)
    assert edge.omega == pytest.approx(-0.8, abs=1e-4)


def test_the_two_ends_of_an_edge_agree_to_the_last_bit():
    ij, ji = make_edge(), make_edge()
    for _, _, _, v, _ in spin(POINTS, lambda t: 0.6 + 0.5 * math.sin(0.3 * t), TS, 2000):
        zdot = relative(v)
        ij.step(zdot)
        ji.step((-zdot[0], -zdot[1]))
    assert ij.position == (-ji.position[0], -ji.position[1])
    assert ij.omega == ji.omega


def test_no_rotation_gives_no_length():
    edge = make_edge()
    for _ in range(1000):
        edge.step((0.001, -0.002))    # below Th1: pure noise, held
    assert edge.position is None and math.isnan(edge.length)


def test_the_rate_is_carried_forward_along_its_line_and_only_as_far_as_it_knows():
    from rospo_estimator.core.rate_prediction import RatePrediction
    ts = 10_000_000                                   # 100 Hz, ns
    rates = RatePrediction(64)
    for k in range(40):
        rates.add(k * ts, 0.5 + 2.0 * k * 0.01)       # omega = 0.5 + 2 t
    newest = 0.5 + 2.0 * 39 * 0.01
    assert rates.at(39 * ts, ts) == newest            # not behind: the newest rate itself
    assert rates.at(30 * ts, ts) == newest
    assert abs(rates.at(49 * ts, ts) - (newest + 2.0 * 0.1)) < 1e-9     # 10 samples ahead, on the line
    assert rates.at(39 * ts + 41 * ts, ts) == newest  # further ahead than it holds rates: no line
    rates.add(20 * ts, 99.0)                          # an older stamp changes nothing
    assert abs(rates.at(49 * ts, ts) - (newest + 0.2)) < 1e-9
    rates.add(39 * ts, newest + 1.0)                  # the same stamp again replaces its rate
    assert rates.at(39 * ts, ts) == newest + 1.0
