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


def _back_after_a_gap(gap_s: float, noise: float = 0.0, seed: int = 0, turn_known: bool = False):
    """The edge's neighbour goes silent at 20 s for gap_s while the load reverses its spin
    (0.9 rad/s, then -0.6 from 21 s): its last rate says nothing of how far the load turned.
    Returns the seconds without a rate after the gap and the worst errors of rate and z_ij
    after (gap_s = 0: the same run uninterrupted)."""
    import random
    rng = random.Random(seed)
    edge = make_edge()
    rate = lambda t: 0.9 if t < 21 else -0.6  # noqa: E731
    back = int(round((20 + gap_s) / TS))
    yaw_at = {}
    not_ready, worst_rate, worst_z = 0, 0.0, 0.0
    for k, yaw, omega, v, r in spin(POINTS, rate, TS, back + 1500):
        yaw_at[k] = yaw
        if 2000 <= k < back:
            continue
        zdot = relative(v)
        zdot = (zdot[0] + rng.gauss(0.0, noise), zdot[1] + rng.gauss(0.0, noise))
        if k == back and gap_s > 0.0:
            if turn_known:
                edge.gap(yaw - yaw_at[1999])
            else:
                edge.lost()
                assert not edge.ready and edge.position is None
            edge.step(zdot, k - 1999)
        else:
            edge.step(zdot)
        if k >= back:
            if not edge.ready:
                not_ready += 1
                continue
            worst_rate = max(worst_rate, abs(edge.omega - omega))
            worst_z = max(worst_z, math.dist(edge.position, (r[0][0] - r[1][0], r[0][1] - r[1][1])))
    return not_ready * TS, worst_rate, worst_z


@pytest.mark.parametrize("gap_s", [1.5, 3.0, 5.0, 8.0])
def test_an_edge_back_after_a_gap_nobody_can_bridge_finds_its_sign_again(gap_s):
    """Turned by its last rate over the gap, the direction came back up to 180 degrees off,
    and with it the rate's sign (0.3 rad/s RMS off for the rest of a live run). The sign is
    found again from the measurements within a window (0.5 s), with no rate published before."""
    waited, worst_rate, worst_z = _back_after_a_gap(gap_s)
    assert waited <= 0.52
    assert worst_rate < 1e-4 and worst_z < 1e-4


def test_an_edge_back_after_a_gap_finds_its_sign_through_noise():
    """Relative velocity noise of 5 mm/s per axis (its directions 1-2 degrees off each sample):
    the sign test waits for enough windows to stand clear of the noise, and is never wrong (a
    wrong sign is 1.2 rad/s and 1.2 m off): the worst errors after are within 1.5 times those of
    the same run uninterrupted (2.5-3.6 cm, 25-35 mrad/s: its direction lags the reversal)."""
    for seed in range(12):
        waited, worst_rate, worst_z = _back_after_a_gap(3.0, noise=0.005, seed=seed)
        _, rate_uninterrupted, z_uninterrupted = _back_after_a_gap(0.0, noise=0.005, seed=seed)
        assert waited < 1.5, seed
        assert worst_rate < 1.5 * rate_uninterrupted and worst_z < 1.5 * z_uninterrupted, (seed, worst_rate, worst_z)


def test_an_edge_turned_over_a_gap_by_a_known_rotation_is_ready_at_once():
    waited, worst_rate, worst_z = _back_after_a_gap(5.0, turn_known=True)
    assert waited == 0.0 and worst_rate < 1e-4 and worst_z < 1e-4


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
