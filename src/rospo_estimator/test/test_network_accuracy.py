"""End to end: the network of four robots on the simulated ROSPO platform, against the truth."""
import itertools
import math

import numpy as np
import pytest

from scenarios import simulated
from rospo_estimator.core.graph import Graph
from rospo_estimator.core.network import LiveNetwork, NetworkRunner
from rospo_estimator.core.params import EstimatorParams
from rospo_estimator.evaluation import agent_metrics, estimate_arrays, spread
from rospo_estimator.sim.inputs import agent_samples
from rospo_estimator.sim.platform import PlatformSimulator
from rospo_estimator.sim.reference import truth_reference
from rospo_estimator.sim.scenario import ROSPO_IDEAL, ROSPO_TURRETS


def run(name):
    traj = simulated(name)
    graph = Graph.build(range(1, 5), traj.scenario.edges)
    net = NetworkRunner(graph, EstimatorParams(num_agents=4, sample_time=1 / traj.scenario.rate_hz))
    results = net.run(agent_samples(traj))
    columns = {a: estimate_arrays([r[a] for r in results]) for a in graph.agents}
    ref = truth_reference(traj)
    return columns, {a: agent_metrics(columns[a], ref, a) for a in graph.agents}


@pytest.fixture(scope="module")
def ideal():
    return run("rospo_ideal")


@pytest.fixture(scope="module")
def noisy():
    return run("rospo_noisy")


def com_offset(name):
    return simulated(name).scenario.com_offset


def test_ideal_scenario_meets_the_accuracy_targets(ideal):
    """Noise-free targets: 1 % in m and J; z_C judged against its size (1.15 cm here), so that
    an estimate of zero fails."""
    _, metrics = ideal
    for agent, m in metrics.items():
        assert m["mass"]["final_error"] < 0.01, (agent, m["mass"])
        assert m["inertia"]["final_error"] < 0.01, (agent, m["inertia"])
        assert m["z_c"]["final_error"] < 0.2 * com_offset("rospo_ideal"), (agent, m["z_c"])
        assert m["omega"]["rms_error_last_third"] < 0.01, (agent, m["omega"])
        assert m["v_c"]["rms_error_last_third"] < 0.01, (agent, m["v_c"])
        assert m["z_i"]["rms_error_last_third"] < 0.01, (agent, m["z_i"])
        for q in m.values():
            assert q["valid_fraction_last_third"] == 1.0


def test_noisy_frictional_scenario_meets_the_accuracy_targets(noisy):
    """Lab noise and Stribeck wheel friction (which the estimator does not model): 5 %, and
    z_C within half its 1.15 cm (zero would be off by all of it)."""
    _, metrics = noisy
    for agent, m in metrics.items():
        assert m["mass"]["final_error"] < 0.05, (agent, m["mass"])
        assert m["inertia"]["final_error"] < 0.05, (agent, m["inertia"])
        assert m["z_c"]["final_error"] < 0.5 * com_offset("rospo_noisy"), (agent, m["z_c"])


@pytest.fixture(scope="module")
def payload():
    return run("rospo_payload")


def test_off_centre_payload_com_is_found(payload):
    """ROSPO's own CoM is only 1 cm from the contact centroid; with a payload it is 10 cm away."""
    _, metrics = payload
    for agent, m in metrics.items():
        assert m["mass"]["final_error"] < 0.05, (agent, m["mass"])
        assert m["inertia"]["final_error"] < 0.05, (agent, m["inertia"])
        assert m["z_c"]["final_error"] < 0.2 * com_offset("rospo_payload"), (agent, m["z_c"])


@pytest.mark.parametrize("scenario", ["ideal", "noisy", "payload"])
def test_robots_agree_more_than_they_err(scenario, request):
    columns, metrics = request.getfixturevalue(scenario)
    for name in ("mass", "inertia", "z_c"):
        mean_error = np.mean([m[name]["final_error"] for m in metrics.values()])
        scale = np.mean([np.linalg.norm(np.atleast_1d(m[name]["final"])) for m in metrics.values()])
        gap = spread(columns, name) / (scale if metrics[1][name]["relative"] else 1.0)
        # m and J go through the agreement average; z_C is each robot's own (a rotating vector
        # is not worth averaging by consensus), so robots may differ by millimetres.
        floor = 3e-3 if name == "z_c" else 1e-3
        assert gap < max(0.5 * mean_error, floor), (name, gap, mean_error)


@pytest.mark.parametrize("max_delay, loss, input_loss", [(1, 0.0, 0.0), (2, 0.1, 0.0), (3, 0.0, 0.0), (2, 0.0, 0.1),
                                                      (5, 0.1, 0.0)])
def test_live_semantics_with_late_and_lost_messages(max_delay, loss, input_loss):
    """Messages late by up to max_delay samples, robots stepping in random order, messages
    lost (10 %), or input samples lost (10 %: the robot skips that sample). The lab-noise
    targets hold (5 %, 2 cm), and z_C within half its 1.15 cm, zero fails. Before the fits
    integrated over the time lost, 10 % of inputs lost gave m 14 % and J 12 % off, flagged
    converged; before each edge scaled its consensus gain by its lag, messages 5 samples late
    made the running sums grow without bound (every message rejected as non-finite)."""
    from rospo_estimator.core.network import LiveNetwork
    traj = simulated("rospo_noisy")
    graph = Graph.build(range(1, 5), traj.scenario.edges)
    net = LiveNetwork(graph, EstimatorParams(num_agents=4), seed=7, max_delay=max_delay, loss=loss,
                      input_loss=input_loss)
    results = net.run(agent_samples(traj))
    ref = truth_reference(traj)
    for a in graph.agents:
        m = agent_metrics(estimate_arrays([r[a] for r in results]), ref, a)
        assert m["mass"]["rms_error_last_third"] < 0.05, (a, m["mass"])
        assert m["inertia"]["rms_error_last_third"] < 0.05, (a, m["inertia"])
        assert m["z_c"]["rms_error_last_third"] < com_offset("rospo_noisy") / 2, (a, m["z_c"])
        assert m["z_i"]["rms_error_last_third"] < 0.02, (a, m["z_i"])
        assert m["omega"]["rms_error_last_third"] < 0.05, (a, m["omega"])
        # Published at every sample the robot handled over the last 20 s (the publishing
        # gates, a std within 60 % of the targets, can hold m back until about 65 s).
        handled = [r[a] for r in results[-2000:] if r[a] is not None]
        assert all(math.isfinite(e.mass + e.inertia + e.z_c[0]) for e in handled), a
        last = [r[a] for r in results if r[a] is not None][-1]
        assert last.rejected_messages == 0
        expected_missed = input_loss * len(results)
        assert abs(last.missed_samples - expected_missed) <= 0.2 * expected_missed + 1, (a, last.missed_samples)


@pytest.mark.parametrize("max_delay, input_loss", [(2, 0.2), (12, 0.0)])
def test_faults_beyond_what_the_team_can_bridge_publish_nothing_wrong(max_delay, input_loss):
    """A fifth of every robot's input samples lost and messages 2 samples late, or messages up
    to 12 samples late: the estimator cannot vouch for m, J and z_C any more; what it still
    publishes is right, and nothing diverges."""
    from rospo_estimator.core.messages import CONVERGED_INERTIA, CONVERGED_MASS
    from rospo_estimator.core.network import LiveNetwork
    traj = simulated("rospo_noisy")
    graph = Graph.build(range(1, 5), traj.scenario.edges)
    net = LiveNetwork(graph, EstimatorParams(num_agents=4), seed=3, max_delay=max_delay, input_loss=input_loss)
    results = net.run(agent_samples(traj))
    ref = truth_reference(traj)
    for row in results:
        for a, e in row.items():
            if e is None:
                continue
            assert not abs(e.mass / ref.mass - 1) > 0.05, (a, e.mass)        # NaN: not published
            assert not abs(e.inertia / ref.inertia - 1) > 0.05, (a, e.inertia)
            if e.converged & CONVERGED_MASS:
                assert abs(e.mass / ref.mass - 1) < 0.05, (a, e.mass)
            if e.converged & CONVERGED_INERTIA:
                assert abs(e.inertia / ref.inertia - 1) < 0.05, (a, e.inertia)
    assert all(e.rejected_messages == 0 for e in results[-1].values() if e is not None)


def _published_errors(results, traj):
    """Per agent, the largest error of any m, J and z_C it published (NaN where none)."""
    sc = traj.scenario
    worst = {}
    for k, row in enumerate(results):
        for a, e in row.items():
            if e is None:
                continue
            w = worst.setdefault(a, [0.0, 0.0, 0.0, 0])
            if not np.isnan(e.mass):
                w[0] = max(w[0], abs(e.mass / sc.mass - 1))
            if not np.isnan(e.inertia):
                w[1] = max(w[1], abs(e.inertia / sc.inertia - 1))
            if not np.isnan(e.z_c[0]):
                w[2] = max(w[2], float(np.hypot(*np.subtract(e.z_c, traj.z_c[k]))))
                w[3] += 1
    return worst


def _live_noisy(network=None, **timing):
    """rospo_noisy through LiveNetwork with this timing: the trajectory, the estimates per
    sample, and each agent's metrics. network: the LiveNetwork's params are taken from it, and
    it is given the network."""
    from rospo_estimator.core.network import LiveNetwork
    traj = simulated("rospo_noisy")
    graph = Graph.build(range(1, 5), traj.scenario.edges)
    params = EstimatorParams(num_agents=4, **(network or {}).get("params", {}))
    net = LiveNetwork(graph, params, seed=7, **timing)
    if network is not None:
        network["net"] = net
    results = net.run(agent_samples(traj))
    ref = truth_reference(traj)
    metrics = {a: agent_metrics(estimate_arrays([r[a] for r in results]), ref, a) for a in graph.agents}
    return traj, results, metrics


def test_long_and_jittered_delays_keep_the_centroid_and_the_fits():
    """Messages 0-8 samples late (up to 90 ms at 100 Hz), 10 % lost. Stage 5 takes each pair of
    states once, both ends alike, and the rate is carried forward over the lag: z_i within
    1 cm, J within 1 %, m within 2 % (1.1 % measured), z_C within three quarters of |z_C| (zero
    fails), every published value
    within the lab targets. Before, z_i was 2.5 cm off, J 4.2 %, and a J 5.0 % off was
    published."""
    traj, results, metrics = _live_noisy(max_delay=8, loss=0.1)
    for a, m in metrics.items():
        assert m["z_i"]["rms_error_last_third"] < 0.01, (a, m["z_i"])
        assert m["inertia"]["rms_error_last_third"] < 0.01, (a, m["inertia"])
        assert m["mass"]["rms_error_last_third"] < 0.02, (a, m["mass"])
        assert m["z_c"]["rms_error_last_third"] < 0.75 * com_offset("rospo_noisy"), (a, m["z_c"])
    for a, (mass, inertia, com, shown) in _published_errors(results, traj).items():
        assert mass < 0.05 and inertia < 0.05 and com < 0.02, (a, mass, inertia, com)
        assert shown > 0.3 * len(results), (a, shown)


class _PhasedDelays(LiveNetwork):
    """Messages 0-1 samples late for 5 s, then 2-4 late for 5 s, and so on: every edge's lag,
    and with it its consensus gain (AgentEstimator._lag_factor), changes every 5 s."""

    def _delay(self) -> int:
        return self.rng.randint(0, 1) if self._k // 500 % 2 == 0 else self.rng.randint(2, 4)


def test_a_consensus_gain_that_changes_with_the_lag_does_not_hold_the_fits():
    """A gain change puts the leader's running sums off their balance, and the robots the
    consensus counts swing for a few samples (4 to 1.4-15 live at 500 Hz). Taken at once for a
    split team, that held the fits 59 times in this run: J published only from 60 s, m never.
    The count must differ from n for half a second: the fits then never hold, and J and m are
    published from about 45 s, within the lab targets (m 1.5 %; steady lags: 0.4 %)."""
    traj = simulated("rospo_noisy")
    graph = Graph.build(range(1, 5), traj.scenario.edges)
    net = _PhasedDelays(graph, EstimatorParams(num_agents=4), seed=3)
    held, settled, results = 0, False, []
    for sample in agent_samples(traj):
        results.append(net.step(sample))
        age = net.agents[1].team_age
        held += settled and age == 0
        settled = age > 0
    assert held == 0
    sc = traj.scenario
    for a in graph.agents:
        first = {q: next(k for k, r in enumerate(results) if r[a] is not None and math.isfinite(getattr(r[a], q)))
                 for q in ("mass", "inertia")}
        assert max(first.values()) < 50 * 100, (a, first)
    for a, (mass, inertia, com, shown) in _published_errors(results, traj).items():
        assert mass < 0.05 and inertia < 0.05 and com < 0.02, (a, mass, inertia, com)
    final = results[-1]
    assert all(abs(final[a].mass / sc.mass - 1) < 0.05 and abs(final[a].inertia / sc.inertia - 1) < 0.05
               for a in graph.agents)


def test_a_delay_of_100_ms_keeps_the_kinematics_and_the_fits():
    """Messages 9-11 samples late (100 ms at 100 Hz). z_i and the rate hold (before, z_i was
    3 cm off and never settled: each edge vector was turned by one sample where it was ten
    old, and the network mean of the centroid states, tracked by a consensus slowed for the
    lag, was 2 cm off). The force and torque totals, tracked by that slowed consensus, are
    each robot's a few per cent off: fitted alone, z_C came out 1.5-2.3 cm off, and the fits
    were held. Stage 9 on the team's mean normal equations (pool_rotation) cancels those
    errors to first order: m, J and z_C are published for most of the last third, m within
    1 %, J 1.5 % and z_C a third of |z_C| (zero fails), and nothing beyond the lab targets."""
    traj, results, metrics = _live_noisy(max_delay=11, min_delay=9)
    for a, m in metrics.items():
        assert m["z_i"]["rms_error_last_third"] < 0.01, (a, m["z_i"])
        assert m["omega"]["rms_error_last_third"] < 0.05, (a, m["omega"])
        assert m["z_i"]["valid_fraction_last_third"] > 0.95, (a, m["z_i"])
        assert m["mass"]["rms_error_last_third"] < 0.01, (a, m["mass"])
        assert m["inertia"]["rms_error_last_third"] < 0.015, (a, m["inertia"])
        assert m["z_c"]["rms_error_last_third"] < com_offset("rospo_noisy") / 3, (a, m["z_c"])
        for q in ("mass", "inertia", "z_c"):
            assert m[q]["valid_fraction_last_third"] > 0.8, (a, q, m[q])
    for a, (mass, inertia, com, shown) in _published_errors(results, traj).items():
        assert mass < 0.05 and inertia < 0.05 and com < 0.02, (a, mass, inertia, com)


@pytest.mark.parametrize("loss", [0.0, 0.1], ids=["late", "late-and-lost"])
def test_a_delay_of_100_ms_with_tree_totals_fits_as_in_lockstep(loss):
    """totals "tree": the net force and torque of each stamp summed exactly up and down a
    spanning tree (spanning_tree.py), paired by stamp with each robot's kinematics of that
    stamp. With messages 9-11 samples late, the consensus' totals carry a tracking error that
    leaves J's and z_C's stds four to five times lockstep's, and J and z_C are first published
    at 54 and 57 s. With the tree's, stage 9's rows carry none: J and z_C are published by
    40 s (lockstep: 31 s, with J's std first held within its share for 5 s), their stds are
    lockstep's (J under 1 %, z_C under 3 mm; with the
    consensus' totals 2.0 % and 8.5 mm), and nothing beyond the lab targets is published.
    Most rows are on the tree's own totals, also with 10 % of the messages lost."""
    network = {"params": {"totals": "tree"}}
    traj, results, metrics = _live_noisy(network, max_delay=11, min_delay=9, loss=loss)
    sc = traj.scenario
    for a, m in metrics.items():
        assert m["mass"]["rms_error_last_third"] < 0.01, (a, m["mass"])
        assert m["inertia"]["rms_error_last_third"] < 0.01, (a, m["inertia"])
        assert m["z_c"]["rms_error_last_third"] < com_offset("rospo_noisy") / 3, (a, m["z_c"])
        rows = [r[a] for r in results]
        first_j = next(k for k, e in enumerate(rows) if e is not None and not math.isnan(e.inertia))
        first_c = next(k for k, e in enumerate(rows) if e is not None and not math.isnan(e.z_c[0]))
        assert max(first_j, first_c) < 40 * sc.rate_hz, (a, first_j, first_c)
        final = rows[-1]
        assert final.inertia_std / final.inertia < 0.01 and final.z_c_std < 0.003, (a, final)
        agent = network["net"].agents[a]
        fitted = agent.tree_rows + agent.tree_held_rows + agent.consensus_rows
        assert agent.tree_rows > 0.95 * fitted, (a, agent.tree_rows, agent.tree_held_rows, agent.consensus_rows)
    for a, (mass, inertia, com, shown) in _published_errors(results, traj).items():
        assert mass < 0.05 and inertia < 0.05 and com < 0.02, (a, mass, inertia, com)


def test_delays_of_100_to_200_ms_with_tree_totals_are_fitted_not_held():
    """Messages 10-20 samples late (100-200 ms at 100 Hz), also with 10 % lost. Beyond 150 ms
    of pairing lag the team's fits held, since the consensus' totals track the turning wrench
    too loosely there: nothing was ever published. The tree's totals are exact at any lag, so
    with them the fits go on up to 0.5 s, and a row whose tree totals never come is a gap
    rather than one on the consensus' (dropped_rows): m, J and z_C are published within 55 s,
    within the lab targets throughout and within 1 %, 1 % and a third of |z_C| in the last third."""
    for loss in (0.0, 0.1):
        network = {"params": {"totals": "tree"}}
        traj, results, metrics = _live_noisy(network, max_delay=20, min_delay=10, loss=loss)
        sc = traj.scenario
        for a, m in metrics.items():
            assert m["mass"]["rms_error_last_third"] < 0.01, (loss, a, m["mass"])
            assert m["inertia"]["rms_error_last_third"] < 0.01, (loss, a, m["inertia"])
            assert m["z_c"]["rms_error_last_third"] < com_offset("rospo_noisy") / 3, (loss, a, m["z_c"])
            rows = [r[a] for r in results]
            first = max(next(k for k, e in enumerate(rows) if e is not None and not math.isnan(value(e)))
                        for value in (lambda e: e.mass, lambda e: e.inertia, lambda e: e.z_c[0]))
            assert first < 55 * sc.rate_hz, (loss, a, first / sc.rate_hz)
        for a, (mass, inertia, com, shown) in _published_errors(results, traj).items():
            assert mass < 0.05 and inertia < 0.05 and com < 0.02, (loss, a, mass, inertia, com)


def test_on_a_12_robot_path_rooted_at_one_end_the_tree_s_totals_are_waited_for_their_round_trip():
    """gen_33015: twelve robots on a path at 100 Hz, lab noise, the tree's root (robot 1) at
    one end, so 11 deep. With messages 9-11 samples late a stamp's totals come back 1.1-2.3 s
    later; waited for tree_max_lag (2 s) only, a fifth of the rows took the consensus' totals
    instead, and nothing was published in 90 s. The wait now follows the round trip at the
    lag (1.5 times 2 (n - 1) hops, 3.6 s here): from 30 s on no row took the consensus'
    totals (measured), m is published through the last third, J and z_C in part of it, and
    nothing beyond the lab targets."""
    from rospo_estimator.sim.generator import scenario
    sc = scenario(33015, noise="lab")
    traj = PlatformSimulator(sc).run()
    n = sc.num_turrets
    graph = Graph.build(range(1, n + 1), sc.edges)
    net = LiveNetwork(graph, EstimatorParams(num_agents=n, sample_time=1 / sc.rate_hz), seed=7, max_delay=11,
                      min_delay=9)
    results = net.run(agent_samples(traj))
    assert n == 12 and sorted(a.tree.depth for a in net.agents.values()) == list(range(12))
    tail = results[2 * len(results) // 3:]
    for a, agent in net.agents.items():
        assert agent.tree.history_ns > 3e9, (a, agent.tree.history_ns)
        rows = [r[a] for r in tail if r[a] is not None]
        assert np.mean([not math.isnan(e.mass) for e in rows]) > 0.9, a
        assert any(not math.isnan(e.inertia) and not math.isnan(e.z_c[0]) for e in rows), a
    for a, (mass, inertia, com, shown) in _published_errors(results, traj).items():
        assert mass < 0.05 and inertia < 0.05 and com < 0.02, (a, mass, inertia, com)


def test_a_delay_of_100_ms_with_each_robot_fitting_alone_holds_the_fits_on_the_consensus_totals():
    """The same, without pool_rotation: on the consensus' totals each robot's own fit would
    publish z_C 2.5 cm off, so beyond 80 ms of lag the team's fits hold, and nothing is
    published rather than that. On the tree's, exact at any lag, they go on (up to 0.5 s),
    and what each robot publishes alone is within the lab targets."""
    from rospo_estimator.core.network import LiveNetwork
    traj = simulated("rospo_noisy")
    graph = Graph.build(range(1, 5), traj.scenario.edges)
    params = EstimatorParams(num_agents=4, pool_rotation=False, totals="consensus")
    results = LiveNetwork(graph, params, seed=7, max_delay=11, min_delay=9).run(agent_samples(traj))
    for a, (mass, inertia, com, shown) in _published_errors(results, traj).items():
        assert mass == inertia == com == shown == 0, (a, mass, inertia, com, shown)
    params = EstimatorParams(num_agents=4, pool_rotation=False, totals="tree")
    results = LiveNetwork(graph, params, seed=7, max_delay=11, min_delay=9).run(agent_samples(traj))
    for a, (mass, inertia, com, shown) in _published_errors(results, traj).items():
        assert shown > 0 and mass < 0.05 and inertia < 0.05 and com < 0.02, (a, mass, inertia, com, shown)


def test_a_robot_that_restarts_rejoins_without_restarting_the_team():
    """Robot 2 is killed and started again at 45 s, losing all it had: its running sums start
    from zero and its edges and centroid settle anew. The others hold their estimates while it
    does (their fits pause on the min-flooded team_age, the team's values of before stand),
    the restarted robot takes z_C from a neighbour at once and m and J from the team once it
    has settled, and nothing off by more than the lab targets is published meanwhile."""
    traj = simulated("rospo_noisy")
    sc = traj.scenario
    graph = Graph.build(range(1, 5), sc.edges)
    net = NetworkRunner(graph, EstimatorParams(num_agents=4, sample_time=1 / sc.rate_hz))
    restart_at = int(45 * sc.rate_hz)
    published = {a: [] for a in graph.agents}
    for k, sample in enumerate(agent_samples(traj)):
        if k == restart_at:
            net.restart(2)
        for a, e in net.step(sample).items():
            if k >= restart_at:
                published[a].append((e.mass / sc.mass - 1, e.inertia / sc.inertia - 1,
                                     float(np.hypot(*np.subtract(e.z_c, traj.z_c[k]))), e.converged))
    for a, rows in published.items():
        rows = np.array(rows)
        err = np.abs(rows[:, :3])
        shown = np.isfinite(err)
        assert np.all(err[shown[:, 0], 0] < 0.05) and np.all(err[shown[:, 1], 1] < 0.05), a
        assert np.all(err[shown[:, 2], 2] < 0.02), a
        if a != 2:         # what was shown stays shown (what was not yet may come later)
            assert not np.any(shown[:-1] & ~shown[1:]), (a, "went NaN while robot 2 restarted")
            assert shown[-1].all(), a
        else:
            assert shown[-1].all() and err[-1, 0] < 0.01 and err[-1, 1] < 0.01 and err[-1, 2] < 0.005
            assert shown[: int(5 * sc.rate_hz)].sum() < 5 * sc.rate_hz     # it starts from nothing


def test_a_neighbour_back_after_seconds_away_leaves_every_rate_right():
    """Robot 2 of the path 1-2-3-4 is killed at 5 s and started again at 10 s (a restart that
    took that long under CPU load failed CI). Each neighbour's edge to it comes back from a gap
    it cannot bridge: robot 3 turns it by the rotation its edge to 4 measured meanwhile, robot
    1, which had no rate while 2 was away, finds the edge's sign again from the measurements.
    Turned by the edge's last rate instead, robot 3's rate was 0.85 rad/s off at worst and
    robot 1's 1.7, for the rest of the run. Now the rates published after the return are as
    right as those of the same run without the fault (RMS 9-12 mrad/s, worst 30-41 with this
    noise), and robot 1 has one again within a second."""
    import itertools
    traj = simulated("rospo_noisy")
    sc = traj.scenario
    graph = Graph.build(range(1, 5), sc.edges)
    assert graph.neighbors(1) == (2,) and graph.neighbors(3) == (2, 4)
    kill, back = int(5 * sc.rate_hz), int(10 * sc.rate_hz)

    def rate_errors(fault: bool):
        net = NetworkRunner(graph, EstimatorParams(num_agents=4, sample_time=1 / sc.rate_hz))
        errors = {a: {} for a in (1, 3, 4)}
        for k, sample in enumerate(itertools.islice(agent_samples(traj), int(30 * sc.rate_hz))):
            if fault and k == kill:
                net.kill(2)
            elif fault and k == back:
                net.restart(2)
            estimates = net.step(sample)
            for a in errors:
                if k >= back and math.isfinite(estimates[a].omega):
                    errors[a][k] = abs(estimates[a].omega - traj.omega[k])
        return errors

    faulty, clean = rate_errors(True), rate_errors(False)
    assert min(faulty[1]) - back < 1.0 * sc.rate_hz
    assert len(faulty[3]) == len(faulty[4]) == int(20 * sc.rate_hz)       # never without a rate
    for a, err in faulty.items():
        ours, theirs = np.array(list(err.values())), np.array(list(clean[a].values()))
        assert ours.max() < 1.1 * theirs.max(), (a, ours.max(), theirs.max())
        assert np.sqrt(np.mean(ours ** 2)) < 1.1 * np.sqrt(np.mean(theirs ** 2)), a


def test_a_restarted_robot_settles_again_under_live_timing():
    """The same restart with live timing (messages up to 2 samples late, random order): the
    restarted robot's centroid and rate come back, and so does every estimate, in target."""
    from rospo_estimator.core.network import LiveNetwork
    traj = simulated("rospo_noisy")
    sc = traj.scenario
    graph = Graph.build(range(1, 5), sc.edges)
    net = LiveNetwork(graph, EstimatorParams(num_agents=4, sample_time=1 / sc.rate_hz), seed=3, max_delay=2)
    for k, sample in enumerate(agent_samples(traj)):
        if k == int(45 * sc.rate_hz):
            net.restart(2)
        estimates = net.step(sample)
    e = estimates[2]
    # 1-2 cm RMS is what every robot's z_i has with this noise and timing, restart or not
    assert np.hypot(*np.subtract(e.z_i, traj.z_i[-1, 1])) < 0.025
    assert abs(e.omega - traj.omega[-1]) < 0.02
    assert abs(e.mass / sc.mass - 1) < 0.05 and abs(e.inertia / sc.inertia - 1) < 0.05
    assert np.hypot(*np.subtract(e.z_c, traj.z_c[-1])) < 0.02


def test_a_robot_that_dies_leaves_the_others_holding_their_values():
    """Robot 2 of the path 1-2-3-4 dies at 50 s; its actuator keeps pushing (the platform runs
    on), so its frozen share in the totals would make any new fit wrong (J went 25 % off). The
    team's fits pause and m and J hold; robot 1, now without a neighbour, has no rate and so
    no body frame: it publishes no z_C and no z_i instead of a stale one."""
    traj = simulated("rospo_noisy")
    graph = Graph.build(range(1, 5), traj.scenario.edges)
    net = NetworkRunner(graph, EstimatorParams(num_agents=4, sample_time=1 / traj.scenario.rate_hz))
    ref = truth_reference(traj)
    samples = agent_samples(traj)
    death = int(50 * traj.scenario.rate_hz)
    for k, sample in enumerate(samples):
        if k == death:
            net.kill(2)
        row = net.step(sample)
        if k < death + 100:
            continue
        for a in (1, 3, 4):
            e = row[a]
            assert abs(e.mass / ref.mass - 1) < 0.02 and abs(e.inertia / ref.inertia - 1) < 0.02, (k, a, e)
            assert e.stale_neighbors == (0 if a == 4 else 1)
            if a == 1:
                assert np.isnan(e.z_c).all() and np.isnan(e.z_i).all() and np.isnan(e.omega)
            else:
                assert np.hypot(*(np.array(e.z_c) - ref.z_c[k])) < com_offset("rospo_noisy") / 3, (k, a)


def test_the_survivors_z_i_stay_about_the_whole_teams_centroid_after_a_death():
    """Robot 2 of a 6-robot ring dies at 45 s. Its state leaves the centroid consensus with its
    edges; robot 1 (its neighbour of smallest id) stands in for it in the network mean, so the
    survivors' z_i stay p_i - p_G of all six contact points: from 10 s after the death on,
    within 5 mm RMS and 2 cm at worst (5-9 mm at worst before it, with this noise). Before,
    every survivor's z_i moved 8 cm, to the survivors' own centroid."""
    from rospo_estimator.sim.platform import PlatformSimulator
    from rospo_estimator.sim.scenario import ring_scenario
    traj = PlatformSimulator(ring_scenario(6, duration=80.0)).run()
    sc = traj.scenario
    graph = Graph.build(range(1, 7), sc.edges)
    net = NetworkRunner(graph, EstimatorParams(num_agents=6, sample_time=1 / sc.rate_hz))
    death = int(45 * sc.rate_hz)
    errors = {a: [] for a in graph.agents if a != 2}
    for k, sample in enumerate(agent_samples(traj)):
        if k == death:
            net.kill(2)
        row = net.step(sample)
        if k > death + 10 * sc.rate_hz:
            for a in errors:
                errors[a].append(float(np.hypot(*np.subtract(row[a].z_i, traj.z_i[k][a - 1]))))
    for a, err in errors.items():
        assert np.all(np.isfinite(err)) and max(err) < 0.02, (a, max(err))
        assert np.sqrt(np.mean(np.square(err))) < 0.005, (a, np.sqrt(np.mean(np.square(err))))


def _step_starving(net: NetworkRunner, sample, starved: set[int]):
    """One sample of the network where the robots in `starved` do not run (a process starved
    of CPU): their last messages stay the newest their neighbours have."""
    outbox, estimates = {}, {}
    for a, agent in net.agents.items():
        if a in net.dead:
            continue
        if a in starved:
            if a in net._outbox:
                outbox[a] = net._outbox[a]
            continue
        inbox = {j: net._outbox[j] for j in agent.neighbors if j in net._outbox}
        kept = {j: sample[j] for j in agent.keeping} if agent.keeping else None
        outbox[a], estimates[a] = agent.step(sample[a], inbox, kept)
    net._outbox = outbox
    return estimates


@pytest.mark.parametrize("starving", [{1: (18.0, 18.9), 3: (21.0, 21.5)},
                                      {1: (16.5, 19.0), 3: (16.5, 19.0), 4: (16.5, 19.0)}],
                         ids=["two-robots", "whole-machine-2.5s"])
def test_a_survivor_starved_of_cpu_after_a_death_is_not_taken_for_gone(starving):
    """A 4-robot ring, robot 2 dies at 16 s; then robot 1, which stands for it, misses 0.9 s
    of samples, and robot 3 0.5 s (a loaded machine: a CI run's agents missed 8-10 % of theirs),
    or the whole machine stalls for 2.5 s. Taken for gone at one neighbor_timeout, robot 1 lost
    its custody of 2 to robot 3 and every survivor's z_i settled 13.6 cm off (|z_2| / 3, the
    centroid of the three) for good; the starved robots' edges came back from their gaps
    turned by their last rates. Now a neighbour is taken for gone after four timeouts of this
    robot's own samples (a stall of its own does not count), and the edges are turned by the
    rate carried over the gap: every survivor's z_i stays within 1 cm RMS of the true one."""
    from rospo_estimator.sim.platform import PlatformSimulator
    from rospo_estimator.sim.scenario import ring_scenario
    traj = PlatformSimulator(ring_scenario(4, duration=30.0)).run()
    sc = traj.scenario
    graph = Graph.build(range(1, 5), sc.edges)
    assert graph.neighbors(2) == (1, 3)
    net = NetworkRunner(graph, EstimatorParams(num_agents=4, sample_time=1 / sc.rate_hz))
    errors = {a: [] for a in (1, 3, 4)}
    for k, sample in enumerate(agent_samples(traj)):
        t = k / sc.rate_hz
        if k == int(16 * sc.rate_hz):
            net.kill(2)
        estimates = _step_starving(net, sample, {a for a, (t0, t1) in starving.items() if t0 <= t < t1})
        for a in errors:
            if t > 22.0 and a in estimates and estimates[a] is not None and math.isfinite(estimates[a].z_i[0]):
                errors[a].append(float(np.hypot(*np.subtract(estimates[a].z_i, traj.z_i[k][a - 1]))))
    assert net.agents[1].keeping == (2,)
    for a, err in errors.items():
        assert len(err) > 0.75 * 8 * sc.rate_hz, (a, len(err))
        assert np.sqrt(np.mean(np.square(err))) < 0.01, (a, np.sqrt(np.mean(np.square(err))))


def test_a_robot_that_dies_early_is_stood_for_and_the_team_still_estimates():
    """Robot 2 of a 6-robot ring dies at 15 s, before any fit has started; its platform runs
    on, and its inputs still come. Robot 1, its neighbour of smallest id, feeds its force and
    torque term into the consensus in its stead, and its state into the centroid's mean: the
    totals still count it, so the fits go on. Every survivor publishes m, J and z_C within
    1 %, 1 % and a quarter of |z_C|. Before, the fits held from the death on, and nothing
    was ever published."""
    from rospo_estimator.sim.platform import PlatformSimulator
    from rospo_estimator.sim.scenario import ring_scenario
    traj = PlatformSimulator(ring_scenario(6, duration=90.0)).run()
    sc = traj.scenario
    graph = Graph.build(range(1, 7), sc.edges)
    net = NetworkRunner(graph, EstimatorParams(num_agents=6, sample_time=1 / sc.rate_hz))
    last = {}
    for k, sample in enumerate(agent_samples(traj)):
        if k == int(15 * sc.rate_hz):
            net.kill(2)
        last = net.step(sample)
    assert net.agents[1].keeping == (2,) and not net.agents[3].keeping
    offset = float(np.hypot(*traj.z_c[-1]))
    for a, e in last.items():
        if a == 2:
            continue
        assert abs(e.mass / sc.mass - 1) < 0.01 and abs(e.inertia / sc.inertia - 1) < 0.01, (a, e.mass, e.inertia)
        assert np.hypot(*np.subtract(e.z_c, traj.z_c[-1])) < offset / 4, (a, e.z_c, traj.z_c[-1])


def test_a_robot_that_starts_late_joins_and_the_team_then_estimates():
    """Robot 3 of four starts 20 s after the others (a member of the graph brought up late).
    Until it runs, the others cannot know the totals and publish no m, J or z_C (NaN, not a
    number of three robots' forces); once it runs, it settles like a restarted robot and every
    robot reaches the noisy scenario's accuracy by the end of the same 120 s run."""
    traj = simulated("rospo_noisy").scenario.with_(duration=120.0)
    from rospo_estimator.sim.platform import PlatformSimulator
    traj = PlatformSimulator(traj).run()
    sc = traj.scenario
    graph = Graph.build(range(1, 5), sc.edges)
    net = NetworkRunner(graph, EstimatorParams(num_agents=4, sample_time=1 / sc.rate_hz))
    net.kill(3)
    joins = int(20 * sc.rate_hz)
    for k, sample in enumerate(agent_samples(traj)):
        if k == joins:
            net.restart(3)
        estimates = net.step(sample)
        if k < joins:
            assert estimates[3] is None
            for a in (1, 2, 4):
                assert np.isnan([estimates[a].mass, estimates[a].inertia, *estimates[a].z_c]).all(), (k, a)
    for a, e in estimates.items():
        assert abs(e.mass / sc.mass - 1) < 0.01 and abs(e.inertia / sc.inertia - 1) < 0.01, (a, e)
        assert np.hypot(*np.subtract(e.z_c, traj.z_c[-1])) < max(0.005, sc.com_offset / 3), a


def test_a_neighbour_ahead_of_us_never_makes_an_age_negative():
    """Live, a neighbour can handle sample k+3 before we handle k: the z_C it relays is then
    'from the future'. Its age must not go below 0 (ages are unsigned on the wire: a negative
    one made rclpy's publish fail with a SystemError, killing the agent, in a 6-robot live run)."""
    import dataclasses
    traj = simulated("rospo_noisy")
    sc = traj.scenario
    graph = Graph.build(range(1, 5), sc.edges)
    net = NetworkRunner(graph, EstimatorParams(num_agents=4, sample_time=1 / sc.rate_hz))
    samples = agent_samples(traj)
    at = int(45 * sc.rate_hz)
    for sample in samples[:at]:
        net.step(sample)
    j = graph.neighbors(1)[0]
    ts_ns = round(1e9 / sc.rate_hz)
    ahead = dataclasses.replace(net.messages[j], stamp_ns=net.messages[j].stamp_ns + 3 * ts_ns,
                                sample=net.messages[j].sample + 3, com_age=0, com_std=1e-6)
    agent = net.agents[1]
    message, estimate = agent.step(samples[at][1], {j: ahead})
    assert message.com_age >= 0 and message.problem() is None
    assert estimate.rejected_messages == 0


def test_a_turret_that_arrives_late_pushes_nothing_until_then_and_the_wrench_is_the_same():
    """Scenario.arrivals: before its time the turret's force is zero, and the others give the
    operator's net force and torque about the CoM exactly, as all four do after."""
    from rospo_estimator.sim.platform import PlatformSimulator
    sc = simulated("rospo_noisy").scenario
    late, all_there = PlatformSimulator(sc.with_(arrivals=((4, 10.0),))), PlatformSimulator(sc)
    rng = np.random.default_rng(3)

    def wrench(sim, forces, yaw):
        c, s = math.cos(yaw), math.sin(yaw)
        return (sum(f[0] for f in forces), sum(f[1] for f in forces),
                sum((c * bx - s * by) * fy - (s * bx + c * by) * fx for (bx, by), (fx, fy) in zip(sim.body, forces)))

    for t in (0.0, 3.3, 9.99, 10.0, 42.0):
        state = tuple(rng.uniform(-1, 1, 6))
        ours, theirs = late._forces(t, state), all_there._forces(t, state)
        assert (ours[3] == (0.0, 0.0)) == (t < 10.0)
        assert np.allclose(wrench(late, ours, state[2]), wrench(all_there, theirs, state[2]), rtol=1e-12, atol=1e-12)
        if t >= 10.0:
            assert ours == theirs


def _joining_run(net_factory, join_at: float, duration: float):
    """rospo_noisy's four robots, of which robot 4 reaches the load (and starts) at join_at;
    the graph file has the path 1-2-3 and num_agents 3, and robot 4 lists 1 and 3."""
    from rospo_estimator.sim.platform import PlatformSimulator
    sc = simulated("rospo_noisy").scenario.with_(duration=duration, arrivals=((4, join_at),))
    traj = PlatformSimulator(sc).run()
    graph = Graph.build(range(1, 4), ((1, 2), (2, 3)))
    net = net_factory(graph, EstimatorParams(num_agents=3, sample_time=1 / sc.rate_hz))
    joins = int(round(join_at * sc.rate_hz))
    # z_C is p_G - p_C, G the contact centroid of the robots the team counts
    centroids = {3: traj.p_i[:, :3].mean(axis=1) - traj.p_c, 4: traj.z_c}
    rows = []
    for k, sample in enumerate(agent_samples(traj)):
        if k == joins:
            net.join(4, (1, 3))
        for a, e in net.step({a: sample[a] for a in net.agents}).items():
            if e is None:
                continue
            size = net.agents[a].team_size
            rows.append((k, a, size, e.mass / sc.mass - 1, e.inertia / sc.inertia - 1,
                         float(np.hypot(*np.subtract(e.z_c, centroids[size][k]))) if size in centroids else np.nan))
    return sc, traj, joins, np.array(rows)


@pytest.mark.parametrize("live", [False, True], ids=["lockstep", "live"])
def test_a_robot_outside_the_graph_file_joins_mid_run_and_the_totals_count_it(live):
    """Robot 4 is in no graph file: robots 1-3 run with num_agents 3 and estimate the load
    alone; at 50 s robot 4 reaches the load and starts, listing 1 and 3 as neighbours. They take
    it as a neighbour from its first message, n becomes 4 for everyone at once (max-flooded),
    and the fits start again: z_C is about the contact centroid, which moved by 13 cm. Nothing
    off by more than the lab targets is published at any time, z_C judged about the centroid of
    the robots each robot counts; at the end every robot is within 1 % and the scenario's z_C
    bound. Live: messages 0-2 samples late, 5 % lost, random order."""
    if live:
        def factory(graph, params):
            return LiveNetwork(graph, params, seed=4, max_delay=2, loss=0.05)
    else:
        factory = NetworkRunner
    sc, traj, joins, rows = _joining_run(factory, 50.0, 130.0)
    k, agent, size = rows[:, 0], rows[:, 1], rows[:, 2]
    assert set(size[k < joins]) == {3} and set(size[k > joins + 0.5 * sc.rate_hz]) == {4}
    before = (k < joins) & (agent == 1)
    assert np.isfinite(rows[before, 3:6]).all(axis=1)[-1], "the three had published m, J and z_C before"
    err = np.abs(rows[:, 3:6])
    for column, bound in ((0, 0.05), (1, 0.05), (2, 0.02)):
        shown = np.isfinite(err[:, column])
        assert np.all(err[shown, column] < bound), (column, err[shown, column].max())
    after = (k > joins) & (k < joins + 5 * sc.rate_hz)
    assert np.isnan(rows[after & (size == 4), 5]).all(), "a z_C of the three was published for the four"
    last = k == k.max()
    assert set(agent[last]) == {1, 2, 3, 4}
    assert np.all(err[last, :2] < 0.01), err[last]
    assert np.all(err[last, 2] < max(0.005, sc.com_offset / 3)), err[last]


# 42 cm from the CoM at 42 degrees: 1.5 cm from ROSPO's first turret (42 cm at 40 degrees).
CLOSE_TO_FIRST = (0.42 * math.cos(math.radians(42.0)), 0.42 * math.sin(math.radians(42.0)))


@pytest.mark.parametrize("graph_kind", ["complete", "bridge"])
def test_two_robots_pushing_close_together_hold_the_team_back_only_where_their_edge_is_a_bridge(graph_kind):
    """ROSPO with a fifth robot 1.5 cm from the first: their ends move apart at 1.2-2 cm/s on
    this load, under direction_threshold, so edge 1-5 never gets a length. On a complete graph
    the others go round it (a common neighbour measured from both ends): the team identifies
    the load as without the fifth robot. Where 1-5 is the fifth robot's only edge, nothing
    tells its position, and the team publishes nothing rather than a centroid of part of it."""
    edges = (tuple(itertools.combinations(range(1, 6), 2)) if graph_kind == "complete"
             else ((2, 3), (3, 4), (4, 1), (1, 5)))
    sc = ROSPO_IDEAL.with_(name=f"close_pair_{graph_kind}", turret_positions=ROSPO_TURRETS + (CLOSE_TO_FIRST,),
                           edges=edges, duration=40.0)
    traj = PlatformSimulator(sc).run()
    graph = Graph.build(range(1, 6), sc.edges)
    net = NetworkRunner(graph, EstimatorParams(num_agents=5, sample_time=1 / sc.rate_hz))
    results = net.run(agent_samples(traj))
    assert not net.agents[1].edges[5].settled and not net.agents[5].edges[1].settled   # the case this is about
    ref = truth_reference(traj)
    for a in graph.agents:
        m = agent_metrics(estimate_arrays([r[a] for r in results]), ref, a)
        if graph_kind == "complete":
            assert m["mass"]["final_error"] < 0.01 and m["inertia"]["final_error"] < 0.01, (a, m["mass"], m["inertia"])
            assert m["z_c"]["final_error"] < 0.05 * sc.com_offset, (a, m["z_c"], sc.com_offset)   # 9 cm off
        else:
            last = results[-1][a]
            assert math.isnan(last.mass) and math.isnan(last.inertia) and math.isnan(last.z_c[0]), (a, last)
