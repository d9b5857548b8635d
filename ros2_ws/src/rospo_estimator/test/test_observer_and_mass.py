"""Stages 9 and 11 on exact rigid-body data."""
import math
import random

import pytest

from rospo_estimator.core.mass import MassEstimator
from rospo_estimator.core.observer import LoadObserver

TS = 0.01
J, ZC = 0.6, (0.05, -0.03)


def rotating_load(steps, friction=(0.0, 0.0)):
    """omega, net force and eta of a load under a rich torque, integrated finely."""
    omega, yaw = 0.5, 0.0
    out = []
    for k in range(steps):
        t = k * TS
        f = (1.0 * math.sin(0.7 * t), 0.8 * math.cos(0.45 * t + 1.0))
        eta = 0.3 * math.sin(0.9 * t) + 0.1 * math.sin(2.3 * t) - 0.5 * (omega - 0.8)
        out.append((omega, f, eta))
        for _ in range(20):
            c, s = math.cos(yaw), math.sin(yaw)
            zc = (c * ZC[0] - s * ZC[1], s * ZC[0] + c * ZC[1])
            torque = eta + zc[0] * f[1] - zc[1] * f[0] - friction[0] * omega - friction[1] * math.tanh(omega / 0.05)
            omega += TS / 20 * torque / J
            yaw += TS / 20 * omega
    return out, (c * ZC[0] - s * ZC[1], s * ZC[0] + c * ZC[1])


@pytest.mark.parametrize("scheme, tolerance", [("midpoint", 0.005), ("backward_euler", 0.03)])
def test_observer_converges_to_inertia_and_com_on_exact_data(scheme, tolerance):
    data, zc_end = rotating_load(15000)
    obs = LoadObserver(TS, 1.0, 20.0, "none", 0.0, initial_inertia=1.5, scheme=scheme)
    prev = data[0][1:]
    for omega, f, eta in data:
        obs.step(omega, *prev)          # forces held over the sample that ends at omega
        prev = (f, eta)
    assert obs.inertia == pytest.approx(J, rel=tolerance)
    assert math.dist(obs.com_offset, zc_end) < tolerance


def test_observer_estimates_friction_when_asked():
    data, _ = rotating_load(30000, friction=(0.2, 0.03))
    plain = LoadObserver(TS, 1.0, 20.0, "none", 0.0, 1.5)
    aware = LoadObserver(TS, 1.0, 20.0, "viscous_coulomb", 5.0, 1.5)
    prev = data[0][1:]
    for omega, f, eta in data:
        plain.step(omega, *prev)
        aware.step(omega, *prev)
        prev = (f, eta)
    assert abs(aware.inertia / J - 1) < 0.03
    assert abs(aware.inertia / J - 1) < abs(plain.inertia / J - 1)
    assert aware.rotational_friction[0] == pytest.approx(0.2, abs=0.05)


@pytest.mark.parametrize("scheme", ["midpoint", "backward_euler"])
@pytest.mark.parametrize("friction", ["none", "viscous_coulomb"])
def test_observer_lyapunov_function_never_increases(friction, scheme):
    """Two observers fed the same signals: their difference contracts in V's norm, every step."""
    rng = random.Random(3)
    a = LoadObserver(TS, 1.0, 20.0, friction, 5.0, 0.4, scheme=scheme)
    b = LoadObserver(TS, 1.0, 20.0, friction, 5.0, 2.0, scheme=scheme)
    active = 4 + (friction == "viscous_coulomb") * 2   # a disabled friction state stays 0
    b.state = [s + rng.uniform(-1, 1) if i < active else s for i, s in enumerate(b.state)]
    v = v0 = a.lyapunov(b)
    for _ in range(3000):
        y, f, eta = rng.uniform(-2, 2), (rng.uniform(-5, 5), rng.uniform(-5, 5)), rng.uniform(-2, 2)
        a.step(y, f, eta)
        b.step(y, f, eta)
        now = a.lyapunov(b)
        assert now <= v * (1 + 1e-12)
        v = now
    assert v < 0.5 * a.lyapunov(LoadObserver(TS, 1.0, 20.0, friction, 5.0, 2.0)) or v < 1e-3
    assert v < v0 * 0.999, "the damping on e3 must take energy out"


def test_mass_with_viscous_and_coulomb_friction():
    m, beta, fc = 5.35, 1.5, 0.4
    est = MassEstimator(TS, 300, "viscous_coulomb", math.inf)
    v = [0.1, 0.0]
    for k in range(9000):
        t = k * TS
        f = (2.0 * math.sin(0.7 * t) + 1.0, 1.5 * math.cos(0.5 * t))
        est.step(tuple(v), f)
        for _ in range(10):
            speed = math.hypot(*v)
            sg = math.tanh(speed / 0.02) / speed if speed else 0.0
            for i in (0, 1):
                v[i] += TS / 10 * (f[i] - beta * v[i] - fc * sg * v[i]) / m
    assert est.mass == pytest.approx(m, rel=0.01)
    assert est.friction[0] == pytest.approx(beta, rel=0.05)
    assert est.friction[1] == pytest.approx(fc, rel=0.1)


def test_no_mass_without_excitation():
    est = MassEstimator(TS, 100, "none", math.inf)
    for _ in range(1000):
        est.step((0.2, 0.0), (0.0, 0.0))
    assert math.isnan(est.mass)
