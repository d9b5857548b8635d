"""The control law, the way back to the rotors and the closed loop, against rigid-body truth."""
import math
import random

import numpy as np
import pytest

from rospo_estimator import closed_loop as cl
from rospo_estimator.core.control import (EXCITE, TRACK, AgentController, ControlParams, Excitation, LoadModel,
                                          Reference, ReferenceFollower, TwistObserver, control_force, team_wrench)
from rospo_estimator.core.messages import Estimate
from rospo_estimator.io.bridge_core import Actuators, CommandCore, turret_command, turret_force
from rospo_estimator.sim.friction_laws import FrictionLaw
from rospo_estimator.sim.scenario import SCENARIOS


def _team(rng, n):
    """Contact points about a random centroid G, a CoM C off it: z_i = p_i - p_G, z_C = p_G - p_C."""
    pts = [(rng.uniform(-0.6, 0.6), rng.uniform(-0.6, 0.6)) for _ in range(n)]
    gx, gy = sum(p[0] for p in pts) / n, sum(p[1] for p in pts) / n
    z = [(x - gx, y - gy) for x, y in pts]
    return z, (rng.uniform(-0.3, 0.3), rng.uniform(-0.3, 0.3))


@pytest.mark.parametrize("seed", range(20))
def test_the_robots_forces_sum_to_the_team_wrench_about_the_com(seed):
    """sum f_i = m u_c and sum (z_i + z_C) x f_i = J u_w: the law's whole point, on random loads,
    teams, states and references (the thesis' p_c in place of p_G breaks both)."""
    rng = random.Random(seed)
    n = rng.randint(2, 12)
    z, z_c = _team(rng, n)
    s = sum(x * x + y * y for x, y in z)
    m, j = rng.uniform(1, 50), rng.uniform(0.1, 10)
    ref = Reference((rng.uniform(-1, 1), rng.uniform(-1, 1)), rng.uniform(-1, 1),
                    (rng.uniform(-1, 1), rng.uniform(-1, 1)), rng.uniform(-1, 1))
    v_c, omega = (rng.uniform(-1, 1), rng.uniform(-1, 1)), rng.uniform(-1, 1)
    p = ControlParams(friction_compensation=False)
    forces = [control_force(LoadModel(m, j, z_c, zi, s, v_c, omega), ref, p, n) for zi in z]
    u_c = [ref.acceleration[k] + p.gain_velocity * (ref.velocity[k] - v_c[k]) for k in (0, 1)]
    u_w = ref.angular_acceleration + p.gain_rate * (ref.omega - omega)
    assert sum(f[0] for f in forces) == pytest.approx(m * u_c[0], abs=1e-9)
    assert sum(f[1] for f in forces) == pytest.approx(m * u_c[1], abs=1e-9)
    torque = sum((zi[0] + z_c[0]) * f[1] - (zi[1] + z_c[1]) * f[0] for zi, f in zip(z, forces))
    assert torque == pytest.approx(j * u_w, abs=1e-9)
    assert abs(m * u_c[0]) + abs(j * u_w) > 1e-3          # not a vacuous check


def test_friction_is_compensated_with_the_estimators_model():
    """Viscous plus Coulomb on v_C and omega, as the fits found them, added to the wrench."""
    model = LoadModel(5.0, 0.6, (0.0, 0.0), (0.3, 0.0), 0.36, (0.2, 0.0), 0.5, (1.5, 0.4), (0.2, 0.03))
    ref = Reference((0.2, 0.0), 0.5)                        # on the reference: only friction is left
    fx, fy, tq = team_wrench(model, ref, ControlParams())
    assert fx == pytest.approx(1.5 * 0.2 + 0.4 * math.tanh(0.2 / 0.02), rel=1e-9) and fy == pytest.approx(0.0)
    assert tq == pytest.approx(0.2 * 0.5 + 0.03 * math.tanh(0.5 / 0.05), rel=1e-9)


@pytest.mark.parametrize("seed", range(10))
def test_turret_commands_invert_the_bridge_within_the_limits(seed):
    rng = random.Random(seed)
    k, yaw, offset = 1.6465e-5, rng.uniform(-3, 3), rng.uniform(-0.3, 0.3)
    force = (rng.uniform(-5, 5), rng.uniform(-5, 5))
    rotor, servo, applied = turret_command(k, force, yaw, offset)
    assert turret_force(k, rotor, servo, offset, yaw) == pytest.approx(force, abs=1e-9)
    assert applied == pytest.approx(force, abs=1e-9)
    # A rotor limit scales the thrust down along the same direction.
    cap = 0.5 * rotor
    rotor2, servo2, applied2 = turret_command(k, force, yaw, offset, rotor_speed_max=cap)
    assert rotor2 == cap and servo2 == pytest.approx(servo)
    assert np.dot(applied2, force) / (np.linalg.norm(applied2) * np.linalg.norm(force)) == pytest.approx(1.0)
    assert np.linalg.norm(applied2) == pytest.approx(0.25 * np.linalg.norm(force))


def test_a_servo_out_of_range_points_at_the_nearer_end_and_pushes_what_it_can():
    k = 1.0
    rotor, servo, applied = turret_command(k, (0.0, 1.0), 0.0, 0.0, servo_range=(-0.5, 0.5))   # asks +pi/2
    assert servo == 0.5
    assert math.hypot(*applied) == pytest.approx(math.cos(math.pi / 2 - 0.5))
    rotor, servo, applied = turret_command(k, (-1.0, 0.0), 0.0, 0.0, servo_range=(-0.5, 0.5))  # behind it
    assert applied == pytest.approx((0.0, 0.0), abs=1e-12)


def test_command_core_waits_for_every_robot_in_lockstep_and_reports_what_the_limits_took():
    core = CommandCore(Actuators(1.0, [0.0, 0.0], rotor_speed_max=1.0), 2, lockstep=True)
    core.yaw.add(100, 0.0)
    core.force_command(0, 100, 0.5, 0.0)
    assert core.resolve() == []
    core.force_command(1, 100, 0.0, 4.0)                 # asks 4 N of a 1 N turret
    ((stamp, joints, error),) = core.resolve()
    assert stamp == 100 and joints[0] == pytest.approx((math.sqrt(0.5), 0.0))
    assert joints[1] == pytest.approx((1.0, math.pi / 2)) and error == pytest.approx((0.0, -3.0))
    core.force_command(0, 200, math.nan, 0.0)
    assert core.rejected == 1


def test_live_command_core_goes_on_without_a_silent_robot():
    core = CommandCore(Actuators(1.0, [0.0, 0.0]), 2, lockstep=False, timeout_ns=150)
    core.yaw.add(0, 0.0)
    core.force_command(0, 100, 1.0, 0.0)
    core.force_command(1, 100, 1.0, 0.0)
    assert len(core.resolve()) == 1
    core.force_command(0, 200, 1.0, 0.0)
    core.force_command(0, 300, 1.0, 0.0)                 # robot 2 said nothing since 100
    core.force_command(0, 400, 1.0, 0.0)                 # a stamp goes out once a newer one begins
    (a, b) = core.resolve()
    assert a[0] == 200 and a[1][1][0] > 0                 # still within the timeout: its last command
    assert b[0] == 300 and b[1][1][0] == 0.0              # beyond it: that turret idles


def test_command_core_keeps_the_yaw_of_the_last_seconds_only():
    """Without control no command ever comes: an hour of yaw at 100 Hz must not pile up in the
    bridge (it did: 9 MB in 15 min). A command within the window still finds its yaw."""
    core = CommandCore(Actuators(1.0, [0.0]), 1, lockstep=True)
    step = 10_000_000
    for k in range(360_000):
        core.platform_yaw(k * step, 1e-6 * k)
    kept = len(core.yaw.stamps)
    assert core.yaw_kept_ns // step <= kept <= core.yaw_kept_ns // step + 2
    stamp = (360_000 - 50) * step                         # half a second back
    core.force_command(0, stamp, 1.0, 0.0)
    ((out, joints, _),) = core.resolve()
    assert out == stamp and joints[0][1] == pytest.approx(-1e-6 * (360_000 - 50))


def test_the_excitation_couples_cancel_and_only_the_push_moves_the_centroid():
    """Before any estimate: each edge's couple sums to zero over the team, so the net force is
    n times the common push, whatever the graph."""
    edges = [(1, 2), (2, 3), (3, 4), (2, 4)]
    nbrs = {a: [b for e in edges for b in e if a in e and b != a] for a in range(1, 5)}
    deg = {a: len(v) for a, v in nbrs.items()}
    p = ControlParams(excite_push=0.1, excite_squeeze=1.0, excite_ramp=0.0)
    ex = {a: Excitation(a, nbrs[a], p) for a in nbrs}
    for t in (0.0, 0.7, 3.1):
        forces = [ex[a].force(t, (0.0, 0.0), {j: (deg[j], None) for j in nbrs[a]}, deg[a]) for a in nbrs]
        net = np.sum(forces, axis=0)
        push = 0.1 * np.array([math.cos(p.excite_push_rate * t), math.sin(p.excite_push_rate * t)])
        assert net == pytest.approx(4 * push, abs=1e-12)
        assert max(np.linalg.norm(f - push) for f in np.array(forces)) > 0.1       # the couples are there


def _estimate(**kw):
    base = dict(agent_id=1, sample=0, stamp_ns=0, mass=math.nan, inertia=math.nan, z_i=(0.3, 0.0),
                z_c=(math.nan, math.nan), omega=0.2, v_c=(math.nan, math.nan), stages_ready=0, rejected_samples=0,
                rejected_messages=0)
    base.update(kw)
    return Estimate(**base)


def test_a_robot_excites_until_every_robot_has_converged_then_tracks_with_the_values_of_then():
    c = AgentController(1, [2], 2, ControlParams(observer_velocity=0.0, observer_rate=0.0))   # the law as printed
    ref = Reference((0.1, 0.0), 0.0)
    conv = 1 | 2 | 4
    c.command(_estimate(mass=5.0, inertia=0.6, z_c=(0.01, 0.0), converged=conv, z_norm2_sum=0.18,
                        team_converged_age=1), (0.0, 0.0), ref)
    assert c.mode == EXCITE                               # its own converged, the team not yet
    c.command(_estimate(stamp_ns=10_000_000, mass=5.0, inertia=0.6, z_c=(0.01, 0.0), converged=conv,
                        z_norm2_sum=0.18, team_converged_age=2, v_c=(0.0, 0.0)), (0.0, 0.0), ref)
    assert c.mode == TRACK and c.switched_at == pytest.approx(0.01)
    f = c.command(_estimate(stamp_ns=20_000_000, mass=math.nan, inertia=math.nan, z_c=(0.01, 0.0),
                            z_norm2_sum=0.18, v_c=(0.0, 0.0)), (0.0, 0.0), ref)
    assert f[0] == pytest.approx(5.0 * 2.0 * 0.1 / 2, rel=1e-6)   # m/n k_v e, with the m of the switch
    assert c.command(None, (0.0, 0.0), ref) == f                  # a rejected sample holds the command
    # z_i unpublished for a sample (the estimator cannot vouch for it): held, turned with the load,
    # not fed as NaN (a live run's force command came out NaN)
    held = c.command(_estimate(stamp_ns=30_000_000, mass=5.0, inertia=0.6, z_c=(0.01, 0.0), z_i=(math.nan, math.nan),
                               z_norm2_sum=0.18, v_c=(0.0, 0.0)), (0.0, 0.0), ref)
    assert held == pytest.approx(f, abs=0.01)       # z_i turned by 2 mrad since


def test_a_robot_that_joined_takes_its_share_once_the_estimator_counts_it():
    """The graph file says two robots; a third joined while they excite, and the estimator's
    totals count it (team_size 3). Each robot then pushes F / 3 once it tracks, not F / 2:
    with the file's n the team pushed half as hard again as the law asks."""
    c = AgentController(1, [2], 2, ControlParams(observer_velocity=0.0, observer_rate=0.0))
    ref = Reference((0.1, 0.0), 0.0)
    common = dict(mass=5.0, inertia=0.6, z_c=(0.01, 0.0), converged=1 | 2 | 4, z_norm2_sum=0.18, v_c=(0.0, 0.0))
    c.command(_estimate(team_size=3, **common), (0.0, 0.0), ref)
    assert c.mode == EXCITE and c.n == 3 and c.pushing == 3
    three = c.command(_estimate(stamp_ns=10_000_000, team_converged_age=3, team_size=3, **common), (0.0, 0.0), ref)
    assert c.mode == TRACK
    assert three[0] == pytest.approx(5.0 * 2.0 * 0.1 / 3, rel=1e-6)
    c.command(_estimate(stamp_ns=20_000_000, team_size=0, **common), (0.0, 0.0), ref)
    assert c.n == 3                                   # 0: unknown, never fewer than counted


def test_a_robot_that_joins_while_the_team_tracks_is_counted_once_the_team_has_converged_again():
    """Two robots track; a third joins (team_size 3). Until every robot's estimates are
    converged again (the flooded count drops, then reaches 3) the two keep their model of two:
    F / 2 each, z_i held and turned by omega, sum |z_k|^2 of before the join, not the
    consensus' transient (-2659 m^2 at a join on rospo_ideal) nor a z_i about a centroid that
    counts a robot which does not push yet. Then each pushes F / 3."""
    c = AgentController(1, [2], 2, ControlParams(observer_velocity=0.0, observer_rate=0.0))
    ref = Reference((0.1, 0.0), 0.0)
    common = dict(mass=5.0, inertia=0.6, converged=1 | 2 | 4, v_c=(0.0, 0.0))
    c.command(_estimate(team_converged_age=3, team_size=2, z_c=(0.01, 0.0), z_norm2_sum=0.18, **common), (0.0, 0.0), ref)
    assert c.mode == TRACK
    two = c.command(_estimate(stamp_ns=10_000_000, team_size=2, z_c=(0.01, 0.0), z_norm2_sum=0.18, **common),
                    (0.0, 0.0), ref)
    assert two[0] == pytest.approx(5.0 * 2.0 * 0.1 / 2, rel=1e-3)
    # the join: the count of before it not yet reset, the consensus in its transient
    joined = c.command(_estimate(stamp_ns=20_000_000, team_size=3, team_converged_age=3, z_i=(0.1, 0.2),
                                 z_c=(math.nan, math.nan), z_norm2_sum=-2659.0, **common), (0.0, 0.0), ref)
    assert c.n == 2 and c.pushing == 2
    assert joined == pytest.approx(two, abs=0.01)
    c.command(_estimate(stamp_ns=30_000_000, team_size=3, z_i=(0.1, 0.2), z_c=(math.nan, math.nan),
                        z_norm2_sum=0.26, **common), (0.0, 0.0), ref)
    assert c.n == 2                                     # not converged again yet
    back = c.command(_estimate(stamp_ns=40_000_000, team_size=3, team_converged_age=3, z_c=(0.01, 0.0),
                               z_norm2_sum=0.26, **common), (0.0, 0.0), ref)
    assert c.n == 3 and c.pushing == 3
    assert back[0] == pytest.approx(5.0 * 2.0 * 0.1 / 3, rel=1e-3)


def test_a_robot_that_waits_for_the_team_pushes_nothing_until_every_robot_has_converged():
    c = AgentController(3, [2], 2, ControlParams(observer_velocity=0.0, observer_rate=0.0, wait_for_team=True))
    ref = Reference((0.1, 0.0), 0.0)
    common = dict(mass=5.0, inertia=0.6, z_c=(0.01, 0.0), converged=1 | 2 | 4, z_norm2_sum=0.18, v_c=(0.0, 0.0),
                  team_size=3)
    assert c.command(_estimate(team_converged_age=2, **common), (0.0, 0.0), ref) == (0.0, 0.0)
    assert c.mode == EXCITE
    f = c.command(_estimate(stamp_ns=10_000_000, team_converged_age=3, **common), (0.0, 0.0), ref)
    assert c.mode == TRACK and f[0] == pytest.approx(5.0 * 2.0 * 0.1 / 3, rel=1e-3)


def test_reference_follower_derives_the_feed_forward_from_the_stamps():
    f = ReferenceFollower()
    f.update(0, (0.0, 0.0), 0.0)
    r = f.update(100_000_000, (0.1, -0.2), 0.05)
    assert r.acceleration == pytest.approx((1.0, -2.0)) and r.angular_acceleration == pytest.approx(0.5)
    assert f.update(50_000_000, (9.0, 9.0), 9.0) is r                  # an older stamp changes nothing


def _observe(late: bool, disturbance: float, noise: float, seconds: float = 20.0, ts: float = 0.01,
             told_late: bool | None = None):
    """One axis x' = u + d, u asked for (a sine less the d found), d not; measured with noise, and one sample late
    where `late` (the observer told so unless told_late says otherwise). Returns the
    observer's state and disturbance errors over the last half."""
    told_late = late if told_late is None else told_late
    rng = np.random.default_rng(7)
    obs = TwistObserver((3.0, 3.0, 3.0))
    obs.state = [0.0, 0.0, 0.0]
    x, previous, u, errors, d_errors = 0.0, 0.0, 0.0, [], []
    for k in range(int(seconds / ts)):
        previous, x = x, x + ts * (u + disturbance)          # the last sample's u, held over it
        measured = (previous if late else x) + rng.normal(0.0, noise)
        got = obs.update(0, ts, measured, 10.0, late=told_late)
        # What a law asks for the next sample: a sine, less the d it cancels.
        u = 0.3 * math.sin(0.7 * k * ts) - obs.disturbance[0]
        obs.asked((u, u, u))
        if k * ts > seconds / 2:
            errors.append(got - x)
            d_errors.append(obs.disturbance[0] - disturbance)
    return np.sqrt(np.mean(np.square(errors))), np.sqrt(np.mean(np.square(d_errors)))


def test_the_observer_finds_the_disturbance_and_keeps_most_of_the_noise_out():
    """The law feeds back the observer's v_C and omega: what the model misses (a constant 0.05
    m/s^2 here) is found, and of 10 mm/s of measurement noise at 100 Hz a fraction reaches the
    state, without the lag a low-pass would add."""
    x_rms, d_rms = _observe(late=False, disturbance=0.05, noise=0.01)
    assert d_rms < 0.01 and x_rms < 0.4 * 0.01


def test_a_measurement_one_sample_late_corrects_the_state_of_then():
    """The estimator's omega is the rate at the previous stamp: taken as of then, the observer
    has none of its lag; taken as of now, it keeps the sample's worth of motion behind."""
    on_time, _ = _observe(late=True, disturbance=0.0, noise=0.0)
    as_if_now, _ = _observe(late=True, disturbance=0.0, noise=0.0, told_late=False)
    assert on_time < 1e-6 and as_if_now > 1e-3


def test_the_known_parameter_controller_takes_the_laws_friction_model_at_its_best_fit():
    """Its friction is the law's own model (viscous plus smoothed Coulomb) fitted to the plant's
    law: exact where the plant's law is of that form, the sliding levels roughly where not."""
    assert cl.law_friction(FrictionLaw("none"), 0.2, 0.02) == pytest.approx((0.0, 0.0), abs=1e-12)
    assert cl.law_friction(FrictionLaw("viscous", viscous=1.5), 0.2, 0.02) == pytest.approx((1.5, 0.0), abs=1e-9)
    b, c = cl.law_friction(FrictionLaw("stribeck", viscous=1.5, coulomb=0.4, breakaway=0.6, stribeck_speed=0.03,
                                       sign_width=0.002), 0.2, 0.02)
    assert 0.0 < b < 1.5 and 0.4 < c < 0.6


def test_on_lab_noise_and_stribeck_wheels_the_loop_tracks_within_1_5_times_the_known_parameter_controller():
    """rospo_noisy: the law on the estimates beside the same law fed the true m, J, z_C, z_i,
    v_C, omega (its friction model at the true parameters), the goal of the closed-loop issue;
    and beside the controller that cancels the plant's own friction law exactly, which the
    law's model cannot (it stays several times better: Stribeck's breakaway)."""
    sc = SCENARIOS["rospo_noisy"].with_(duration=200.0)
    v, w = cl.closed_loop_run(sc).rms()
    v0, w0 = cl.known_parameter_run(sc).rms()
    v1, w1 = cl.known_parameter_run(sc, friction="exact").rms()
    assert v < 1.5 * v0 and w < 1.5 * w0
    assert v1 < v0 and w1 < w0


def test_the_closed_loop_tracks_like_the_known_parameter_controller_once_identified():
    """ROSPO without noise: the robots excite, identify the load, switch together and track a
    velocity step, a turn in place and a combined move about as well as the same law fed the truth."""
    sc = SCENARIOS["rospo_ideal"].with_(duration=80.0)
    rec = cl.closed_loop_run(sc)
    known = cl.known_parameter_run(sc)
    switched = set(rec.switched_at.values())
    assert len(switched) == 1 and None not in switched and max(switched) < 0.6 * 80.0
    first_track = next(k for k, m in enumerate(rec.modes) if m)
    assert rec.modes[first_track] == 4                   # all four at the same sample
    v, w = rec.rms()
    v0, w0 = known.rms()
    assert v < 0.005 and w < 0.005                       # 3 cm/s and 0.05 rad/s are the goals
    assert v < 5 * v0 + 1e-3 and w < 5 * w0 + 1e-3
    ref = np.asarray(rec.reference)
    assert np.ptp(ref[:, 2]) > 0.5 and np.ptp(ref[:, 0]) > 0.2       # it did have to move
    m_used = rec.estimates[1][-1][1]
    assert m_used == pytest.approx(sc.mass, rel=0.015)
    # At constant velocity, no turn asked: omega holds 0 (robots whose disturbance estimates
    # disagreed pushed a standing torque: 1.8 mrad/s off).
    t, omega = np.asarray(rec.t), np.asarray(rec.omega)
    steady = (t > 0.6 * 80.0 + 5.0) & (t < 0.733 * 80.0)
    assert abs(omega[steady].mean()) < 2e-4


def test_a_robot_that_dies_leaves_the_team_and_the_rest_keep_tracking():
    """Robot 4 of the path 1-2-3-4 dies after the switch (its turret idles). Its neighbour finds
    it silent, the exchange floods who and where it was, and the other three take it out of
    the law (n', their own centroid, sum |z_k|^2): they track about as well as the four did."""
    sc = SCENARIOS["rospo_ideal"].with_(duration=90.0)
    rec = cl.closed_loop_run(sc, kill=(4, 45.0))
    v, w = rec.rms()
    assert v < 0.003 and w < 0.01
    assert all(at is None for at in rec.stopped_at.values())      # the graph holds together: nobody stops
    blind = cl.closed_loop_run(sc, kill=(4, 45.0), estimator=cl.estimator_params(sc, neighbor_timeout=1e6))
    v_blind, _ = blind.rms()
    assert v_blind > 5 * v                    # without it (the dead robot never noticed), much worse


def test_a_robot_that_joins_while_the_team_excites_switches_with_it_and_the_four_track():
    """Robot 4 is in no graph file: 1-2-3 excite as a team of three (num_agents 3); at 10 s
    robot 4 reaches the load and starts, listing 3. The totals count it, the fits start again,
    and all four switch to the law together, each counting n = 4: they track about as the
    four of the graph file do (0.7 mm/s and 0.6 mrad/s, against 0.4 and 0.6)."""
    sc = SCENARIOS["rospo_ideal"].with_(duration=90.0)
    rec = cl.closed_loop_run(sc, join=(4, 10.0, (3,)))
    switched = [rec.switched_at[a] for a in (1, 2, 3, 4)]
    assert all(s is not None and s > 10.0 for s in switched) and max(switched) - min(switched) < 0.1, switched
    assert rec.counted == {1: 4, 2: 4, 3: 4, 4: 4}
    v, w = rec.rms()
    assert v < 0.003 and w < 0.01


def test_a_robot_that_joins_while_the_team_tracks_leaves_the_tracking_as_it_was():
    """The three track from about 26 s; robot 4 joins at 50 s. Its excitation, and a law on
    the estimator's z_i and sum |z_k|^2 through the join, drove the load 30-90 mm/s off its
    reference for the rest of the run. Now robot 4 pushes nothing until the team's estimates
    converge again (here they do not: a tracking reference does not excite the fits), and
    the three keep their model of three: they track within the same bounds as before."""
    sc = SCENARIOS["rospo_ideal"].with_(duration=90.0)
    rec = cl.closed_loop_run(sc, join=(4, 50.0, (3,)))
    assert all(rec.switched_at[a] is not None and rec.switched_at[a] < 40.0 for a in (1, 2, 3))
    assert rec.switched_at[4] is None and rec.counted[1] == 3
    t, modes = np.asarray(rec.t), np.asarray(rec.modes)
    assert set(modes[t > 40.0]) == {3}
    v, w = rec.rms()
    assert v < 0.003 and w < 0.01, (v, w)


def test_a_robot_that_joins_while_the_load_only_translates_leaves_its_neighbours_rate_alone():
    """rospo_noisy: the three track; robot 4 joins at 60 s listing robot 1, while the load moves
    in a straight line (the turn comes at 66 s). The new edge's length came from noise, and once
    the load turned, robot 1's rate was 8.8 mrad/s off on average (46 RMS) for 5 s, and the
    loop 4.7 mrad/s off over the last third; a joined edge now gives its rate once its length
    has settled: 2.0 mrad/s (no join: 1.5)."""
    sc = SCENARIOS["rospo_noisy"].with_(duration=90.0)
    rec = cl.closed_loop_run(sc, join=(4, 60.0, (1,)))
    assert rec.switched_at[4] is None and rec.counted[1] == 3
    v, w = rec.rms()
    assert v < 0.003 and w < 0.003, (v, w)


def test_a_robot_whose_death_splits_the_graph_makes_the_others_stop_the_load():
    """Robot 2 of the path dies at 60 s, the load moving at 0.15 m/s: robot 1 is cut off (no
    edge left, no rate) and robots 3 and 4 cannot tell whether it still pushes. The law has no
    model left (tracking on, the load was driven up to 150 mm/s off its reference, for good), so
    every survivor finds the team split, and brakes its own contact point: the load comes to
    rest and stays there."""
    sc = SCENARIOS["rospo_ideal"].with_(duration=90.0)
    rec = cl.closed_loop_run(sc, kill=(2, 60.0))
    assert rec.stopped_at[2] is None                      # dead before it could
    for a in (1, 3, 4):
        # found gone after 4 neighbor_timeouts (2 s), the team found split for SPLIT_HOLD (0.5 s)
        assert rec.stopped_at[a] is not None and 62.0 < rec.stopped_at[a] < 63.0, rec.stopped_at
    t, v_c = np.asarray(rec.t), np.asarray(rec.v_c)
    assert np.linalg.norm(v_c[np.searchsorted(t, 60.0)]) > 0.14     # it was moving
    rest = cl.at_rest_from(rec.t, rec.v_c, rec.omega)
    assert rest is not None and rest < 75.0, rest
