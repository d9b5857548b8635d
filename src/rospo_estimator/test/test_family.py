"""The randomized family of experiments, the centralized oracle, and the estimator judged on both."""
import ast
import math
from pathlib import Path

import numpy as np
import pytest

from rospo_estimator.oracle import causal_oracle_errors, oracle_errors
from rospo_estimator.sim.generator import FRICTION_CLASSES, GRAPH_KINDS, NOISE_CLASSES, scenario
from rospo_estimator.sim.judge import judge
from rospo_estimator.sim.operator import Reference
from rospo_estimator.sim.platform import PlatformSimulator
from rospo_estimator.sim.scenario import OPERATOR_STYLES, SCENARIOS

SIM = Path(__file__).resolve().parents[1] / "rospo_estimator" / "sim"


def test_the_simulator_shares_no_code_with_the_estimator_model():
    """No inverse crime: the simulator's physics imports nothing of the estimator's core."""
    for path in SIM.glob("*.py"):
        if path.name in ("inputs.py", "judge.py"):       # adapters: measurements in, scores out
            continue
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and node.module:
                assert "core" not in node.module.split("."), f"{path.name} imports {node.module}"


def test_family_members_are_reproducible_and_cover_every_class():
    assert scenario(7) == scenario(7)
    assert scenario(7) != scenario(8)
    members = [scenario(s) for s in range(300)]
    assert {m.noise_class for m in members} == set(NOISE_CLASSES)
    assert {m.friction.translation.law for m in members} == set(FRICTION_CLASSES)
    assert {m.graph_kind for m in members} == set(GRAPH_KINDS)
    assert {m.operator.style for m in members} == set(OPERATOR_STYLES)
    assert min(m.num_turrets for m in members) == 3 and max(m.num_turrets for m in members) == 12
    assert max(m.com_offset for m in members) > 0.3 and min(m.mass for m in members) < 2 < 40 < max(m.mass for m in members)
    assert {m.rate_hz for m in members} >= {50.0, 500.0}


@pytest.mark.parametrize("style", OPERATOR_STYLES)
def test_operator_keeps_omega_one_signed_then_swings_and_its_derivative_is_consistent(style):
    sc = scenario(3).with_(operator=scenario(3).operator.__class__(style=style, spin_until=20.0, seed=3))
    ref = Reference(sc.operator, 90.0)
    t = np.arange(0.0, 90.0, 0.01)
    om = np.array([ref(x)[2] for x in t])
    dom = np.array([ref(x)[3] for x in t])
    assert om[t < 20.0].min() > 0.0 and om[t > 25.0].min() < 0.0
    integral = om[0] + np.concatenate([[0.0], np.cumsum(0.5 * (dom[1:] + dom[:-1]) * np.diff(t))])
    assert np.max(np.abs(integral - om)) < 1e-3            # continuous, and dom is its derivative


def test_the_simulated_load_obeys_its_laws_of_motion():
    """Rigid body: every contact velocity is v_C + omega Q (p_i - p_C); without friction the
    net force is m dv_C/dt (the forces are held over each sample)."""
    sc = scenario(11, noise="none", friction="none", duration=10.0)
    traj = PlatformSimulator(sc).run()
    r = traj.p_i - traj.p_c[:, None, :]
    rigid = traj.v_c[:, None, :] + traj.omega[:, None, None] * np.stack([-r[..., 1], r[..., 0]], -1)
    assert np.max(np.abs(rigid - traj.v_i)) < 1e-9
    dv = np.diff(traj.v_c, axis=0) * sc.rate_hz
    assert np.max(np.abs(sc.mass * dv - traj.f_i[:-1].sum(axis=1))) < 1e-6 * sc.mass


def test_the_oracle_recovers_the_load_from_exact_signals():
    """From the velocities and forces the robots see (the layout too: integrated relative
    velocities keep their lengths), as from motion-capture positions."""
    from rospo_estimator.oracle import layout_from_velocities
    traj = PlatformSimulator(SCENARIOS["rospo_payload"].with_(noise=SCENARIOS["rospo_ideal"].noise)).run()
    p = layout_from_velocities(traj.t, traj.measured["v_i"])
    z = p - p.mean(axis=1, keepdims=True)
    assert np.max(np.abs(z - traj.z_i)) < 1e-3 * np.max(np.abs(traj.z_i))
    for layout in ("velocities", "mocap"):
        err = oracle_errors(traj, layout=layout)
        assert err["mass"] < 0.01 and err["inertia"] < 0.01 and err["z_c"] < 0.002, (layout, err)
    err = causal_oracle_errors(traj)       # fitted at times in the last third, on what came by then
    assert err["mass"] < 0.01 and err["inertia"] < 0.01 and err["z_c"] < 0.002, err


@pytest.mark.parametrize("seed, noise", [(14, "none"), (4, "none"), (13, "lab"), (18, "lab")])
def test_family_members_meet_the_targets_and_never_claim_a_wrong_convergence(seed, noise):
    """Unseen loads (not the ones the defaults were chosen on), scored against their size:
    an estimate of zero, or of a typical load, fails every check here."""
    scores = judge(scenario(seed, noise=noise, rate_hz=100.0))
    target = {"none": (0.01, 0.01, 0.005), "lab": (0.05, 0.05, 0.02)}[noise]
    for q, tol in zip(("mass", "inertia", "z_c"), target):
        assert scores[q]["rms_last_third"] < tol, (q, scores[q], scores["oracle"])
        assert scores[q]["converged_wrong"] == 0, (q, scores[q])
        assert scores[q]["ready_last_third"] == 1.0
    assert scores["z_c"]["rms_last_third"] < 0.2 * scores["com_offset_m"]        # zero would give 100 %


def test_on_a_slow_star_every_robot_publishes_the_best_placed_robots_values():
    """Ten robots on a star at 50 Hz: the leaves see the net wrench through one hub, late, and
    fitted alone they could not vouch for J and z_C. They publish the J of the team's mean
    normal equations, the precision-weighted m and the hub's relayed z_C, inside the lab targets, over the last 20 s (m comes out
    at about 64 s, once its std is within 3 %), NaN at 1 % of the samples at most (where the
    team's std, an average by consensus, jumps for a sample)."""
    from rospo_estimator.core.graph import Graph
    from rospo_estimator.core.network import NetworkRunner
    from rospo_estimator.core.params import EstimatorParams
    from rospo_estimator.sim.inputs import agent_samples
    sc = scenario(175, noise="lab", rate_hz=50.0)
    assert sc.graph_kind == "star" and sc.num_turrets == 10
    traj = PlatformSimulator(sc).run()
    n = sc.num_turrets
    net = NetworkRunner(Graph.build(range(1, n + 1), sc.edges), EstimatorParams(num_agents=n, sample_time=1 / sc.rate_hz))
    tail = len(traj.t) - int(20 * sc.rate_hz)
    errors, own = [], []
    for k, sample in enumerate(agent_samples(traj)):
        estimates = net.step(sample)
        if k >= tail:
            for a, e in estimates.items():
                errors.append((abs(e.mass / sc.mass - 1), abs(e.inertia / sc.inertia - 1),
                               math.dist(e.z_c, traj.z_c[k])))
                own.append(abs(net.agents[a]._own.inertia / sc.inertia - 1))
    errors = np.array(errors)
    assert np.mean(np.isfinite(errors)) > 0.99
    rms = np.sqrt(np.nanmean(errors ** 2, axis=0))
    assert rms[0] < 0.05 and rms[1] < 0.05 and rms[2] < min(0.02, 0.2 * sc.com_offset), rms
    # Each robot's own fit is the team's mean normal equations (pool_rotation), so the leaves
    # vouch for J themselves (NaN counted as a miss); fitted alone, they were more than twice
    # as far off as the team's value.
    own = np.where(np.isfinite(own), own, 1.0)
    assert np.sqrt(np.mean(own ** 2)) < 0.01


def test_a_value_is_published_only_once_it_has_held_still_so_none_is_off_by_more_than_the_targets():
    """Three robots on a ring at 50 Hz, noise-free, with viscous and Coulomb friction: the first
    solves of J were 7-12 % off while their std said under 10 %, and were published (351
    samples off by more than 5 %). A value is published now only once it has stayed within the
    lab targets of one value for publish_hold; every std published is positive."""
    from rospo_estimator.core.graph import Graph
    from rospo_estimator.core.network import NetworkRunner
    from rospo_estimator.core.params import EstimatorParams
    from rospo_estimator.sim.inputs import agent_samples
    sc = scenario(8022, noise="none")
    assert sc.num_turrets == 3 and sc.rate_hz == 50.0
    traj = PlatformSimulator(sc).run()
    n = sc.num_turrets
    net = NetworkRunner(Graph.build(range(1, n + 1), sc.edges), EstimatorParams(num_agents=n, sample_time=1 / sc.rate_hz))
    tail = 2 * len(traj.t) // 3
    errors, first = [], {}
    for k, sample in enumerate(agent_samples(traj)):
        for a, e in net.step(sample).items():
            err = (abs(e.mass / sc.mass - 1), abs(e.inertia / sc.inertia - 1), math.dist(e.z_c, traj.z_c[k]))
            for q, value, std in zip("mJz", (e.mass, e.inertia, e.z_c[0]), (e.mass_std, e.inertia_std, e.z_c_std)):
                assert math.isnan(value) == math.isnan(std) and not std <= 0.0, (q, value, std)
                if not math.isnan(value):
                    first.setdefault((a, q), traj.t[k])
            assert not err[0] > 0.05 and not err[1] > 0.05 and not err[2] > 0.02, (a, traj.t[k], err)
            if k >= tail:
                errors.append(err)
    errors = np.array(errors)
    assert np.all(np.isfinite(errors))                                   # published throughout the last third
    rms = np.sqrt(np.mean(errors ** 2, axis=0))
    assert rms[0] < 0.01 and rms[1] < 0.01 and rms[2] < min(0.005, 0.2 * sc.com_offset), rms
    assert len(first) == 3 * n and max(first.values()) < 60.0            # and not held back for ever


def test_a_value_is_published_only_with_a_std_within_the_share_of_the_targets_and_z_c_with_j():
    """Five robots on a ring at 250 Hz, lab noise, hard Coulomb wheels, CoM 32 cm off: the
    first solves of stage 9 left out the Coulomb term the data were starting to call for, and
    z_C was published 2.4 cm off with a std of 5 mm (3147 samples beyond the 2 cm target). Now
    the std counts the term left out; a value is published only at samples where its std is
    within publish_std_share (0.6) of the targets (3 %, 1.2 cm), and z_C only with the J of its fit."""
    from rospo_estimator.core.graph import Graph
    from rospo_estimator.core.network import NetworkRunner
    from rospo_estimator.core.params import EstimatorParams
    from rospo_estimator.sim.inputs import agent_samples
    sc = scenario(21018, noise="lab")
    assert sc.num_turrets == 5 and sc.rate_hz == 250.0 and sc.com_offset > 0.3
    traj = PlatformSimulator(sc).run()
    n = sc.num_turrets
    net = NetworkRunner(Graph.build(range(1, n + 1), sc.edges), EstimatorParams(num_agents=n, sample_time=1 / sc.rate_hz))
    shown = 0
    for k, sample in enumerate(agent_samples(traj)):
        for a, e in net.step(sample).items():
            assert not e.mass_std > 0.03 * e.mass and not e.inertia_std > 0.03 * e.inertia and not e.z_c_std > 0.012
            if math.isnan(e.z_c[0]):
                continue
            assert not math.isnan(e.inertia), (a, traj.t[k])
            assert math.dist(e.z_c, traj.z_c[k]) < 0.02, (a, traj.t[k], math.dist(e.z_c, traj.z_c[k]))
            shown += 1
    assert shown > 0.4 * n * len(traj.t)          # and published for most of the run


def test_j_and_m_are_first_published_only_after_their_std_held_within_the_share_for_5_s():
    """Twelve robots on a star at 50 Hz, noise-free, a chirp: with the tree's exact totals the
    pooled J's std fell to 2.3 % while its first solves were still 5.1 % low, and every robot
    published that J for a tenth of a second (gen_33043). J's and m's first claim now waits
    until the std has been within publish_std_share for publish_hold (5 s): J is first
    published 2.7 % low, nothing is published beyond the targets, and J is published through
    the last third within the noise-free target."""
    scores = judge(scenario(33043, noise="none"))
    assert scores["n"] == 12 and scores["rate_hz"] == 50.0 and scores["graph"] == "star"
    for q in ("mass", "inertia", "z_c"):
        assert scores[q]["published_wrong"] == 0 and scores[q]["converged_wrong"] == 0, (q, scores[q])
    assert scores["inertia"]["ready_last_third"] == 1.0 and scores["inertia"]["rms_last_third"] < 0.01, scores["inertia"]


def test_z_c_waits_for_its_j_not_for_a_run_of_its_own_std():
    """Nine noise-free robots on a star at 250 Hz, the CoM 30 cm off (gen_33077): held until
    its own std had stayed within the share (1.2 cm) for 5 s, z_C, 0.8 mm off, was never
    published in the last third. It comes only with a J whose first claim has waited, and
    is published with it."""
    scores = judge(scenario(33077, noise="none"))
    assert scores["n"] == 9 and scores["rate_hz"] == 250.0
    assert scores["z_c"]["ready_last_third"] > 0.1 and scores["z_c"]["within_target"], scores["z_c"]
    assert scores["z_c"]["published_wrong"] == 0, scores["z_c"]


def test_at_500_hz_z_c_turns_with_a_frame_that_does_not_pass_on_the_edges_noise():
    """Four robots on a star at 500 Hz, lab noise, the CoM 34 cm off: the body frame was
    pulled towards its edge's measured direction with a gain of 0.1 per sample, a time
    constant of 20 ms at this rate, and the direction's noise turned every published z_C
    with it: 2.0 mm off (RMS, last third, worst robot) against the oracle's 0.39 mm, nearly
    all of it across z_C. With the gain of a Kalman filter against the direction's own
    noise (0.005 a sample here, at most the 0.1 of before), 0.79 mm."""
    scores = judge(scenario(27010, noise="lab"))
    assert scores["n"] == 4 and scores["rate_hz"] == 500.0 and scores["com_offset_m"] > 0.3
    assert scores["z_c"]["ready_last_third"] == 1.0
    assert scores["z_c"]["rms_last_third"] < 2.5 * scores["oracle"]["z_c"], (scores["z_c"], scores["oracle"])
    for q in ("mass", "inertia"):
        assert scores[q]["rms_last_third"] < 0.01, (q, scores[q])


def test_v_c_noise_at_the_mass_windows_ends_does_not_bias_the_mass():
    """Eight robots on a ring at 50 Hz, lab noise: each robot's v_C carries its own
    motion-capture noise into stage 11 as a regressor, which took m 0.29 % low with a std
    that claimed half that (|error| / std 1.8), whatever the length of the run. Through a
    moving average of v_C and the force alike, 0.14 %, within the causal oracle's 0.19 %
    (the centralized fit of every robot's velocities up to each time)."""
    scores = judge(scenario(28026, noise="lab"))
    assert scores["n"] == 8 and scores["rate_hz"] == 50.0
    mass = scores["mass"]
    assert mass["ready_last_third"] == 1.0
    assert mass["rms_last_third"] < 1.2 * scores["oracle_causal"]["mass"], (mass, scores["oracle_causal"])
    assert mass["error_per_std"] < 1.5, mass


def test_with_four_consensus_stages_an_agreement_average_that_jumps_is_not_published():
    """Four stages (the default below 75 samples/s; here asked for at 100 Hz), 11 robots on a
    random graph, noise-free: a robot's weight changing at once is a step into the agreement
    average, and the cascade carried it into a neighbour's m, 6 % off for one sample with a std
    of 2 % (gen_29024). An average that moves by more than its std from one sample to the next
    is not taken (the robot's own value is): nothing beyond the targets is published."""
    scores = judge(scenario(29024, noise="none"), consensus_order=4)
    assert scores["rate_hz"] == 100.0 and scores["n"] == 11
    for q, tol in zip(("mass", "inertia", "z_c"), (0.01, 0.01, 0.005)):
        assert scores[q]["ready_last_third"] == 1.0 and scores[q]["rms_last_third"] < tol, (q, scores[q])
        assert scores[q]["published_wrong"] == 0 and scores[q]["converged_wrong"] == 0, (q, scores[q])


def test_a_slow_star_at_100_hz_fits_j_with_a_fourth_stage_on_the_net_wrench():
    """Twelve robots on a star at 100 Hz, noise-free, hard Coulomb friction: the pooled stage
    9's residual holds the consensus' tracking error of the net torque, and with three stages
    its J std stayed at 3.4 % to the end (J and z_C NaN throughout). The net wrench runs four
    below 150 samples/s (the centroid and the counts three): J and z_C are published, in target."""
    scores = judge(scenario(29003, noise="none"))
    assert scores["rate_hz"] == 100.0 and scores["n"] == 12 and scores["graph"] == "star"
    for q, tol in zip(("mass", "inertia", "z_c"), (0.01, 0.01, 0.005)):
        assert scores[q]["ready_last_third"] == 1.0 and scores[q]["rms_last_third"] < tol, (q, scores[q])
        assert scores[q]["published_wrong"] == 0 and scores[q]["converged_wrong"] == 0, (q, scores[q])
