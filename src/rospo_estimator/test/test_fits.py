"""Stages 9 and 11 as least squares, on exact rigid-body data and on invariants of the fit."""
import math
import random

import numpy as np
import pytest

from rospo_estimator.core.friction import slow_weight
from rospo_estimator.core.least_squares import NestedLeastSquares
from rospo_estimator.core.mass_fit import MassFit
from rospo_estimator.core.rotation_fit import RotationFit

TS = 0.01
J, C = 0.6, (0.05, -0.03)         # inertia, z_C in the body frame


def hard_friction(viscous, coulomb):
    return lambda omega: viscous * omega + coulomb * max(-1, min(1, omega / 1e-3))


def stribeck_friction(viscous, coulomb, breakaway, speed):
    """Breakaway above the sliding level near rest, and a hard sign: a creeping load sticks."""
    def friction(omega):
        level = coulomb + (breakaway - coulomb) * math.exp(-(omega / speed) ** 2)
        return viscous * omega + level * max(-1.0, min(1.0, omega / 1e-3))
    return friction


def rotating_load(seconds, viscous=0.0, coulomb=0.0, noise=0.0, seed=1, friction=None):
    """(omega, body frame, net force, eta) per sample of a load under a rich torque, integrated
    finely; forces held over each sample. Friction uses a hard sign, not the fit's tanh."""
    friction = friction or hard_friction(viscous, coulomb)
    rng = random.Random(seed)
    omega, yaw = 0.5, 0.3
    out = []
    for k in range(int(seconds / TS)):
        t = k * TS
        f = (3.0 * math.sin(0.7 * t), 2.4 * math.cos(0.45 * t + 1.0))
        eta = 0.3 * math.sin(0.9 * t) + 0.1 * math.sin(2.3 * t) - 0.5 * (omega - 0.6 * math.cos(0.2 * t))
        frame = (math.cos(yaw), math.sin(yaw))
        out.append((omega + rng.gauss(0, noise), frame, f, eta))
        for _ in range(20):
            c, s = math.cos(yaw), math.sin(yaw)
            zc = (c * C[0] - s * C[1], s * C[0] + c * C[1])
            torque = eta + zc[0] * f[1] - zc[1] * f[0] - friction(omega)
            omega += TS / 20 * torque / J
            yaw += TS / 20 * omega
    return out


def fit_rotation(data, friction="auto", slow_rate=0.0):
    fit = RotationFit(TS, 150, 2, math.inf, friction, slow_rate=slow_rate, slow_share=0.5)
    prev = data[0]
    for omega, frame, f, eta in data:
        fit.step(omega, frame, prev[2], prev[3])       # forces of the sample that ends at omega
        prev = (omega, frame, f, eta)
    return fit


def test_rotation_fit_is_exact_on_exact_data_and_finds_no_friction():
    fit = fit_rotation(rotating_load(120))
    assert fit.inertia == pytest.approx(J, rel=2e-4)
    assert math.dist(fit.com_offset((1.0, 0.0)), C) < 1e-4
    # Friction absent: no Coulomb term, and at most a viscous one at the discretization's level.
    assert fit.fit.columns <= 4 and abs(fit.friction[0]) < 1e-4 and fit.friction[1] == 0.0
    assert fit.inertia_std < 0.005 * J


def test_rotation_fit_finds_friction_only_where_there_is_some():
    fit = fit_rotation(rotating_load(120, viscous=0.2, coulomb=0.03))
    assert fit.fit.columns == 5
    assert fit.inertia == pytest.approx(J, rel=0.02)
    assert fit.friction[0] == pytest.approx(0.2, rel=0.15)
    plain = fit_rotation(rotating_load(120, viscous=0.2, coulomb=0.03), friction="none")
    assert abs(plain.inertia / J - 1) > 5 * abs(fit.inertia / J - 1)


def test_rows_of_a_creeping_load_count_less_where_no_smooth_friction_law_holds():
    """Stribeck friction with a hard sign: each time the rate passes through zero the load
    sticks for a while (15 % of the run below 0.1 rad/s), which no viscous and smooth-Coulomb
    model explains. Weighting rows by the share of their window spent that slow keeps J and
    z_C, and their std, those of a load that never creeps; unweighted, the same rows leave the
    std several times larger and z_C a millimetre off."""
    data = rotating_load(120, friction=stribeck_friction(0.1, 0.04, 0.08, 0.05))
    assert 0.1 < sum(abs(omega) < 0.1 for omega, *_ in data) / len(data) < 0.2
    weighted, plain = fit_rotation(data, slow_rate=0.1), fit_rotation(data)
    assert weighted.inertia == pytest.approx(J, rel=0.005) and weighted.inertia_std < 0.003 * J
    assert math.dist(weighted.com_offset((1.0, 0.0)), C) < 2e-4 and weighted.com_std < 5e-4
    assert plain.inertia_std > 3 * weighted.inertia_std
    assert math.dist(plain.com_offset((1.0, 0.0)), C) > 5 * math.dist(weighted.com_offset((1.0, 0.0)), C)


def test_slow_weight_falls_from_one_to_zero_with_the_slow_share():
    assert slow_weight(0.0, 0.5) == 1.0
    assert slow_weight(0.25, 0.5) == pytest.approx(0.5)
    assert slow_weight(0.5, 0.5) == 0.0 and slow_weight(1.0, 0.5) == 0.0
    assert slow_weight(0.9, math.inf) == 1.0


def test_a_rows_weight_scales_its_information_and_a_zero_weight_row_counts_for_nothing():
    rng = np.random.default_rng(5)
    x = rng.normal(size=(300, 2))
    y = x @ np.array([1.5, -0.4]) + rng.normal(scale=0.1, size=300)
    weights = rng.uniform(0.0, 1.0, size=300)
    weights[::7] = 0.0
    weighted, scaled = (NestedLeastSquares(2, (1, 2), 50.0, rows_per_window=1) for _ in range(2))
    for lo in range(0, 300, 30):
        part = slice(lo, lo + 30)
        weighted.add(x[part], y[part], weights[part])
        root = np.sqrt(weights[part])[:, None]
        scaled.add(x[part] * root, y[part] * root[:, 0])
    assert np.allclose(weighted.a, scaled.a) and np.allclose(weighted.b, scaled.b)
    assert np.isclose(weighted.yy, scaled.yy)
    decay = math.exp(-1.0 / 50.0) ** np.arange(299, -1, -1)      # forgetting, newest row last
    assert weighted.count == pytest.approx(float(np.sum(weights * decay)), rel=1e-9)
    empty = NestedLeastSquares(2, (1, 2), math.inf, rows_per_window=1)
    empty.add(x[:10], y[:10], [0.0] * 10)
    assert empty.count == 0.0 and empty.yy == 0.0


def test_the_teams_mean_normal_equations_cancel_errors_that_sum_to_zero():
    """Two robots whose body frames differ (0.7 and -1.9 rad from the load's) and whose net
    force and torque err by opposite amounts, as two robots' consensus totals do (the errors
    sum to zero over the team). Fitted alone each is off; solving the mean of their normal
    equations, turned into one frame (pool_rotation), each gets the load back: the torque's
    errors cancel exactly, the force's (in the regressors) to first order."""
    data = rotating_load(120)
    offsets = (0.7, -1.9)
    own, pooled = [], []
    for sign, offset in zip((1.0, -1.0), offsets):
        alone = RotationFit(TS, 150, 2, math.inf)
        team = RotationFit(TS, 150, 2, math.inf, pooled=True)
        prev = data[0]
        for k, (omega, frame, f, eta) in enumerate(data):
            t = k * TS
            c, s_ = math.cos(offset), math.sin(offset)
            turned = (c * frame[0] - s_ * frame[1], s_ * frame[0] + c * frame[1])
            e = sign * 0.1
            force = (prev[2][0] + e * math.sin(1.1 * t), prev[2][1] + e * math.cos(0.8 * t))
            torque = prev[3] + sign * 0.06 * math.sin(1.3 * t + 0.4)
            for fit in (alone, team):
                fit.step(omega, turned, force, torque)
            prev = (omega, frame, f, eta)
        own.append((alone, turned))
        pooled.append((team, turned, (math.cos(offset), math.sin(offset))))
    sums = [team.team_sums(turn) for team, _, turn in pooled]
    mean = [(x + y) / 2 for x, y in zip(*sums)]
    truth = _world_com(data[-1][1])
    for (team, frame, turn), (alone, _) in zip(pooled, own):
        team.solve_team(mean, turn)
        assert team.inertia == pytest.approx(J, rel=5e-4)
        assert math.dist(team.com_offset(frame), truth) < 2e-4
        assert abs(alone.inertia / J - 1) > 5 * abs(team.inertia / J - 1)
        assert math.dist(alone.com_offset(frame), truth) > 3 * math.dist(team.com_offset(frame), truth)


def _world_com(load_frame):
    """z_C in the world for the load's frame: C turned by its yaw."""
    c, s = load_frame
    return (c * C[0] - s * C[1], s * C[0] + c * C[1])


def test_rotation_uncertainty_covers_the_error_under_noise():
    """Over seeds, the published one-sigma band holds the truth about as often as it should."""
    inside = 0
    for seed in range(8):
        fit = fit_rotation(rotating_load(90, noise=0.01, seed=seed))
        inside += abs(fit.inertia - J) <= 2.0 * fit.inertia_std
        assert fit.inertia_std > 0.0
    assert inside >= 6



def pushed_by_three(seconds):
    """(omega, load frame, each robot's world force, each robot's z_i) per sample: three robots
    at body-fixed points about their centroid push a load whose net torque is theirs, with
    forces held over each sample, integrated finely."""
    body = ((0.4, 0.1), (-0.3, 0.25), (-0.1, -0.35))
    omega, yaw = 0.5, 0.3
    out = []
    for k in range(int(seconds / TS)):
        t = k * TS
        forces = [(2.0 * math.sin(0.7 * t + i) + 0.5, 1.6 * math.cos((0.45 + 0.2 * i) * t + 1.0)) for i in range(3)]
        out.append((omega, (math.cos(yaw), math.sin(yaw)), forces, yaw))
        for _ in range(20):
            c, s = math.cos(yaw), math.sin(yaw)
            torque = 0.0
            for (bx, by), (fx, fy) in zip(body, forces):
                zx, zy = c * bx - s * by, s * bx + c * by
                torque += zx * fy - zy * fx
            fx, fy = sum(f[0] for f in forces), sum(f[1] for f in forces)
            zc = (c * C[0] - s * C[1], s * C[0] + c * C[1])
            torque += zc[0] * fy - zc[1] * fx - 0.3 * omega
            omega += TS / 20 * torque / J
            yaw += TS / 20 * omega
    return body, out


def test_the_std_counts_robots_whose_thrust_is_off():
    """Each robot's thrust off by its own factor (1 + mu), mu of standard deviation 1 %: the
    torque and force the team measures are off, no residual shows it (the data stay exact for
    another load), and the fit is off by a first-order amount in the mu. Over many draws of the
    mu the std from the thrust block (thrust_tolerance) matches the errors' spread, for J and
    z_C (1.02 and 1.13 times it); without the block the residual's std is a fifth of it. Each robot's body frame is its own (turned
    from the load's), as on the real graph, so the block is turned like the sums."""
    tolerance = 0.01
    body, data = pushed_by_three(60)
    offsets = (0.7, -1.9, 2.4)
    rng = random.Random(4)
    errors, stds, bare = [], [], []
    for draw in range(24):
        mu = [rng.gauss(0.0, tolerance) for _ in body]
        fits = [RotationFit(TS, 150, 2, math.inf, "viscous", pooled=True, thrust_tolerance=tolerance)
                for _ in body]
        prev = data[0]
        for omega, frame, forces, yaw in data:
            c, s = math.cos(yaw), math.sin(yaw)
            measured = [((1 + m) * fx, (1 + m) * fy) for m, (fx, fy) in zip(mu, prev[2])]
            own = []
            for (bx, by), (fx, fy) in zip(body, measured):
                zx, zy = c * bx - s * by, s * bx + c * by
                own.append(zx * fy - zy * fx)
            net = (sum(f[0] for f in measured), sum(f[1] for f in measured))
            for fit, offset, f_i, t_i in zip(fits, offsets, measured, own):
                turned = (math.cos(yaw + offset), math.sin(yaw + offset))
                fit.step(omega, turned, net, sum(own), 1, f_i, t_i)
            prev = (omega, frame, forces, yaw)
        turns = [(math.cos(o), math.sin(o)) for o in offsets]
        sums = [fit.team_sums(turn) for fit, turn in zip(fits, turns)]
        mean = [sum(v) / 3 for v in zip(*sums)]
        fit, turn = fits[0], turns[0]
        k = len(mean) - 15
        fit.solve_team(mean[:k] + [0.0] * 15, turn, 3.0)
        bare.append((fit.inertia_std, fit.com_std))
        fit.solve_team(mean, turn, 3.0)
        frame = (math.cos(data[-1][3] + offsets[0]), math.sin(data[-1][3] + offsets[0]))
        truth = _world_com((math.cos(data[-1][3]), math.sin(data[-1][3])))
        errors.append((fit.inertia - J, *np.subtract(fit.com_offset(frame), truth)))
        stds.append((fit.inertia_std, fit.com_std))
    errors, stds = np.array(errors), np.array(stds)
    spread_j = math.sqrt(np.mean(errors[:, 0] ** 2))
    spread_c = math.sqrt(np.mean(errors[:, 1] ** 2 + errors[:, 2] ** 2))
    assert spread_j > 1e-4 * J and spread_c > 1e-4               # the mismatch does move the fit
    assert 0.6 < np.median(stds[:, 0]) / spread_j < 1.6
    # com_std is the larger principal std: between the error's rms per axis and its radius
    assert 0.5 < np.median(stds[:, 1]) / spread_c < 1.6
    # without the block, the residual's std sees a fifth of it (0.22 and 0.17 of the spread)
    assert np.median([b[0] for b in bare]) < 0.4 * spread_j and np.median([b[1] for b in bare]) < 0.4 * spread_c


@pytest.mark.parametrize("smoothing", [1, 10])
def test_mass_fit_with_friction_and_without(smoothing):
    """Also through the moving average of v_C and every integrand alike: it commutes with the
    law, and lags nothing."""
    m, beta, fc = 5.35, 1.5, 0.4
    for friction in (0.0, 1.0):
        est = MassFit(TS, 300, 2, math.inf, "auto", smoothing=smoothing)
        v = [0.1, 0.0]
        for k in range(9000):
            t = k * TS
            f = (2.0 * math.sin(0.7 * t) + 1.0, 1.5 * math.cos(0.5 * t))
            est.step(tuple(v), f)
            for _ in range(10):
                speed = math.hypot(*v)
                sg = min(1.0, speed / 1e-3) / speed if speed else 0.0
                for i in (0, 1):
                    v[i] += TS / 10 * (f[i] - friction * (beta * v[i] + fc * sg * v[i])) / m
        assert est.mass == pytest.approx(m, rel=0.01)
        if friction:
            assert est.fit.columns >= 2 and est.friction[0] == pytest.approx(beta, rel=0.1)
        else:
            assert est.fit.columns == 1 and est.friction == (0.0, 0.0)


def pushed_mass(seed, velocity_noise=0.0, force_noise=0.0, seconds=60.0, m=5.35, push=(2.0, 1.0, 1.5),
                smoothing=1):
    """(relative error, relative std) of a mass fit on a load under a rich push (amplitudes of
    its three tones, N), told v_C with white noise of velocity_noise (m/s) and the net force
    with white noise of force_noise (N), per sample."""
    rng = random.Random(seed)
    est = MassFit(TS, 300, 2, math.inf, "none", smoothing=smoothing)
    v = [0.1, 0.0]
    a, b, c = push
    for k in range(int(seconds / TS)):
        t = k * TS
        f = (a * math.sin(0.7 * t) + b * math.sin(2.1 * t), c * math.cos(0.5 * t + 0.3 * seed))
        for i in (0, 1):
            v[i] += TS * f[i] / m                        # f held over the sample that ends at v
        est.step((v[0] + rng.gauss(0, velocity_noise), v[1] + rng.gauss(0, velocity_noise)),
                 (f[0] + rng.gauss(0, force_noise), f[1] + rng.gauss(0, force_noise)))
    return est.mass / m - 1.0, est.mass_std / m


@pytest.mark.parametrize("tolerances", [(0.01, 0.01, 0.01), (0.003, 0.003, 0.03)])
def test_the_mass_std_counts_robots_whose_thrust_is_off(tolerances):
    """Stage 11 as stage 9: three robots push, each measures its thrust off by its own factor
    (1 + mu), mu of standard deviation its own tolerance, and the net force is their sum. Over
    many draws the mass std, given the team's thrust block as the agents pool it, matches the
    errors' spread (0.91 times it with 1 % each, the spread 0.77 % of m; 0.93 with one robot
    at 3 % and two at 0.3 %, each declaring its own, where the worst one's for all gives 5.9);
    the residual's std alone is 0.12 and 0.31 times it."""
    m = 5.35
    rng = random.Random(5)
    errors, stds, bare, worst_stds = [], [], [], []
    for draw in range(24):
        mu = [rng.gauss(0.0, tolerance) for tolerance in tolerances]
        fits = [MassFit(TS, 300, 2, math.inf, "auto", smoothing=10, thrust_tolerance=tolerance)
                for tolerance in tolerances]
        # the same robots all declaring the worst one's tolerance (what one number for all asks)
        worst = [MassFit(TS, 300, 2, math.inf, "auto", smoothing=10, thrust_tolerance=max(tolerances))
                 for _ in tolerances] if len(set(tolerances)) > 1 else []
        alone = MassFit(TS, 300, 2, math.inf, "auto", smoothing=10)
        v = [0.1, 0.0]
        for k in range(6000):
            t = k * TS
            pushes = [(2.0 * math.sin(0.7 * t) + 0.5, 0.3 * math.cos(1.3 * t)),
                      (0.4 * math.sin(2.1 * t), 1.5 * math.cos(0.5 * t)),
                      (0.8 * math.cos(0.9 * t + 1.0), -0.6 * math.sin(1.7 * t) + 0.2)]
            for i in (0, 1):
                v[i] += TS * sum(f[i] for f in pushes) / m
            measured = [((1 + e) * fx, (1 + e) * fy) for e, (fx, fy) in zip(mu, pushes)]
            net = (sum(f[0] for f in measured), sum(f[1] for f in measured))
            for team in (fits, worst):
                for fit, own in zip(team, measured):
                    fit.step(tuple(v), net, 1, 0.0, own)
                if k % 10 == 0 and team:                     # as the agents pool it
                    mean = [sum(b) / 3 for b in zip(*(fit.thrust_block() for fit in team))]
                    for fit in team:
                        fit.team_thrust(mean, 3.0)
            alone.step(tuple(v), net)
        errors.append(fits[0].mass - m)
        stds.append(fits[0].mass_std)
        bare.append(alone.mass_std)
        worst_stds.extend([worst[0].mass_std] if worst else [])
    spread = math.sqrt(np.mean(np.square(errors)))
    assert spread > 1e-3 * m                                 # the mismatch does move the mass
    assert all(fit.mass == pytest.approx(fits[0].mass, rel=1e-9) for fit in fits)
    assert 0.6 < np.median(stds) / spread < 1.6, (np.median(stds), spread)
    assert np.median(bare) < 0.4 * spread, (np.median(bare), spread)
    if worst_stds:      # the worst robot's tolerance for all: too cautious
        assert np.median(worst_stds) / spread > 1.6, (np.median(worst_stds), spread)


@pytest.mark.parametrize("noise", [{"velocity_noise": 0.005}, {"force_noise": 0.1}])
def test_mass_std_is_neither_over_nor_under_confident(noise):
    """Over seeds, |error| / std sits near a calibrated Gaussian's (median 0.67). Noise at a
    window's ends (velocities) is a sample's own and counts once; noise in the integrand
    (forces) is shared by the overlapping windows. Counting the first as the second made the
    std several times too large (median ratio 0.1 and below); not counting the second, too small."""
    ratios = sorted(abs(err) / std for err, std in (pushed_mass(seed, **noise) for seed in range(12)))
    median = 0.5 * (ratios[5] + ratios[6])
    assert 0.25 < median < 1.5, ratios
    assert sum(r <= 2.0 for r in ratios) >= 9, ratios


def test_noise_on_v_c_does_not_bias_the_mass_low():
    """v_C is a regressor: its noise at a window's ends takes m low by m var(noise) / var(Delta
    v_C), however long the run (0.24 % here, beyond the 0.19 % std the fit claims). Through a moving
    average of v_C and the force alike (10 samples) the bias shrinks tenfold, and the std,
    counting how the averaged ends' noise is shared by neighbouring rows, still covers the error."""
    gentle = {"velocity_noise": 0.005, "push": (0.3, 0.3, 0.45)}   # v_C changes by a few cm/s a window
    plain = [pushed_mass(seed, **gentle) for seed in range(6)]
    smoothed = [pushed_mass(seed, smoothing=10, **gentle) for seed in range(6)]
    assert all(err < 0.0 for err, _ in plain) and sum(err for err, _ in plain) / 6 < -0.002, plain
    assert abs(sum(err for err, _ in smoothed) / 6) < 0.001, smoothed
    ratios = sorted(abs(err) / std for err, std in smoothed)
    assert 0.2 < 0.5 * (ratios[2] + ratios[3]) < 1.5, ratios
    assert sum(r <= 2.5 for r in ratios) >= 5, ratios


def test_mass_rows_weighted_by_how_well_z_c_was_known():
    """v_C = v_i - omega Q (z_i + z_C): while the team's z_C is still centimetres off, the v_C
    the fit sees carries omega Q times that error. Rows from then must not bias the mass for the
    fit's whole memory: told the z_C std, the fit weights them down."""
    m = 6.2
    results = {}
    for told in (False, True):
        est = MassFit(TS, 300, 2, 60.0, "auto")
        v, yaw = [0.1, 0.0], 0.0
        for k in range(9000):
            t = k * TS
            omega = 0.8 + 0.5 * math.sin(0.3 * t)
            yaw += omega * TS
            push = 1.0 + 0.8 * math.sin(0.7 * t)            # a push turning with the load
            f = (push * math.cos(yaw), push * math.sin(yaw))
            err = 0.06 * math.exp(-t / 8.0)                 # z_C error, m, body-fixed direction
            ex, ey = err * math.cos(yaw + 1.0), err * math.sin(yaw + 1.0)
            seen = (v[0] + omega * ey, v[1] - omega * ex)   # v_C - omega Q e
            est.step(seen, f, 1, err + 0.001 if told else 0.0)
            for i in (0, 1):
                v[i] += TS * f[i] / m
        results[told] = abs(est.mass / m - 1.0)
    assert results[True] < 0.003
    assert results[False] > 3 * results[True]           # the check can fail: unweighted is biased


def test_no_fit_without_excitation():
    """A load that does not move identifies nothing: no number, rather than a wrong one."""
    est = MassFit(TS, 100, 2, math.inf)
    rot = RotationFit(TS, 100, 2, math.inf)
    for _ in range(2000):
        est.step((0.2, 0.0), (0.0, 0.0))
        rot.step(0.0, (1.0, 0.0), (0.0, 0.0), 0.0)
    assert est.fit is None or est.fit.excitation < 1e-3 or not est.mass_std < 0.1 * abs(est.mass)
    assert rot.fit is None or rot.fit.excitation < 1e-3


def test_nested_least_squares_selects_the_smallest_sufficient_model():
    rng = np.random.default_rng(3)
    x = rng.normal(size=(4000, 3))
    for truth, expect in (((2.0, 0.0, 0.0), 1), ((2.0, 0.5, 0.0), 2), ((2.0, 0.5, -0.3), 3)):
        ls = NestedLeastSquares(3, (1, 2, 3), math.inf, rows_per_window=1)
        y = x @ np.array(truth) + rng.normal(scale=0.05, size=len(x))
        for chunk in range(0, len(x), 100):
            ls.add(x[chunk:chunk + 100], y[chunk:chunk + 100])
        fit = ls.solve()
        assert fit.columns == expect
        assert np.allclose(fit.theta, truth, atol=0.01)


def test_a_term_left_out_counts_in_the_std():
    """A second column the data call for, but not yet strongly enough to be chosen (F between
    1 and the bar): the smaller model's value is biased by the column left out, by 6-7 of its
    residual standard deviations. The std reported covers it: it counts the two models'
    difference (less its share of noise) as a squared bias."""
    rng = np.random.default_rng(5)
    x0 = rng.normal(size=40)
    x = np.column_stack([x0, 0.9 * x0 + 0.3 * rng.normal(size=40)])
    y = x @ np.array([1.0, 0.6]) + rng.normal(scale=0.5, size=40)
    fits = {}
    for models in ((1,), (1, 2)):
        ls = NestedLeastSquares(2, models, math.inf, rows_per_window=1)
        ls.add(x, y)
        fits[models] = ls.solve()
    alone, nested = fits[(1,)], fits[(1, 2)]
    assert nested.columns == 1 and nested.theta[0] == pytest.approx(alone.theta[0])
    error = abs(nested.theta[0] - 1.0)
    assert error > 4 * alone.std(0)                     # the residuals cannot see the bias
    assert error < 2 * nested.std(0)                    # the model's uncertainty does


def test_team_sums_with_a_mean_residual_below_zero_still_solve():
    """The team's mean sums come through a consensus, whose transients can carry a mean of
    the robots' own residuals below zero (a closed loop met one): the fit falls back on the
    mean sums' residual instead of taking a square root of less than zero."""
    rng = np.random.default_rng(6)
    x = rng.normal(size=(400, 2))
    y = x @ np.array([1.5, -0.5]) + rng.normal(scale=0.1, size=400)
    ls = NestedLeastSquares(2, (1, 2), math.inf, rows_per_window=1)
    ls.add(x, y)
    sums = ls.sums()
    sums[-2:] = [-1e-3, -1e-3]                           # the own residuals, per model
    fit = ls.solve(sums)
    assert fit.columns == 2 and np.allclose(fit.theta, (1.5, -0.5), atol=0.02)
    assert math.isfinite(fit.residual_rms) and fit.residual_rms > 0.0 and all(math.isfinite(fit.std(i)) and fit.std(i) > 0 for i in range(2))


def test_forgetting_follows_a_change():
    rng = np.random.default_rng(4)
    ls = NestedLeastSquares(1, (1,), memory_rows=200, rows_per_window=1)
    for slope in (1.0, 3.0):
        for _ in range(30):
            x = rng.normal(size=(50, 1))
            ls.add(x, slope * x[:, 0])
    assert ls.solve().theta[0] == pytest.approx(3.0, rel=1e-3)


def test_steady_holds_a_value_only_while_it_stays_within_its_tolerance():
    from rospo_estimator.core.steady import Steady
    s = Steady(hold_ns=5)
    assert [s.update(t, (1.0,), 0.1) for t in range(7)] == [False] * 5 + [True] * 2
    assert not s.update(7, (1.2,), 0.1)                  # moved: anchored anew, the hold starts again
    assert [s.update(t, (1.25,), 0.1) for t in range(8, 13)] == [False] * 4 + [True]
    s.reset()
    assert not s.active and not s.update(13, (1.25,), 0.1)
    assert Steady(hold_ns=0).update(0, (0.0, 0.0), 0.0)


@pytest.mark.parametrize("window, stride", [(7, 1), (12, 3), (10, 4), (3, 5)])
def test_windowed_rows_are_differences_over_exactly_one_window(window, stride):
    """Rows every `stride` samples, each the change of the point and the integrals over the last
    `window` samples, also after a reset (a window never spans it); the window keeps only the
    samples a row will start from."""
    from rospo_estimator.core.windowed import WindowedIntegrals
    rng = random.Random(window * 10 + stride)
    win = WindowedIntegrals(2, window, stride)
    points, sums, rows = [], [], 0
    for k in range(120):
        if k == 50:
            win.reset()
            points, sums = [], []
        inc = (rng.random(), rng.random())
        point = (rng.random(),)
        total = [a + b for a, b in zip(sums[-1] if sums else win.sums, inc)]
        points.append(point)
        sums.append(total)
        row = win.push(point, inc)
        since = len(points) - 1 - window          # samples beyond the first whole window
        if since >= 0 and since % stride == stride - 1:
            rows += 1
            assert row is not None
            assert row[0] == pytest.approx((point[0] - points[-1 - window][0],))
            assert row[1] == pytest.approx([a - b for a, b in zip(total, sums[-1 - window])])
        else:
            assert row is None
        assert len(win._history) <= window // stride + 2
    assert rows >= (50 - window) // stride + (70 - window) // stride - 2
