"""One robot's estimator: bad input is rejected, counted, and changes nothing."""
import dataclasses
import math

import pytest

from scenarios import simulated
from rospo_estimator.core.graph import Graph, GraphError
from rospo_estimator.core.messages import Measurement
from rospo_estimator.core.network import NetworkRunner
from rospo_estimator.core.params import EstimatorParams
from rospo_estimator.sim.inputs import agent_samples

GRAPH = Graph.build([1, 2, 3, 4], [[1, 2], [2, 3], [3, 4]])
PARAMS = EstimatorParams(num_agents=4)


def numbers(estimate):
    d = dataclasses.asdict(estimate)
    # Counters; and the message robot 2 sends after its bad sample is not delivered below, so
    # its neighbours count it lost.
    for key in ("sample", "rejected_samples", "rejected_messages", "lost_messages"):
        d.pop(key)
    return repr(d)          # NaN-aware: every float to the last digit, nan as 'nan'


@pytest.mark.parametrize("bad", [
    lambda m: dataclasses.replace(m, stamp_ns=m.stamp_ns + 5_000_000, velocity=(math.nan, 0.0)),
    lambda m: dataclasses.replace(m, stamp_ns=m.stamp_ns + 5_000_000, force=(0.0, math.inf)),
    lambda m: dataclasses.replace(m, stamp_ns=m.stamp_ns + 5_000_000, torque=-math.inf),
    lambda m: dataclasses.replace(m, stamp_ns=m.stamp_ns - 30_000_000),                  # stale
    lambda m: m,                                                                           # repeated
], ids=["nan-velocity", "inf-force", "inf-torque", "stale", "repeated"])
def test_bad_sample_is_rejected_counted_and_changes_nothing(bad):
    samples = agent_samples(simulated("rospo_noisy"))[:5000]
    clean, dirty = NetworkRunner(GRAPH, PARAMS), NetworkRunner(GRAPH, PARAMS)
    for k, sample in enumerate(samples):
        clean_out = clean.step(sample)
        dirty_out = dirty.step(sample)
        if k == 4500:
            # Robot 2 gets one bad sample after sample k: it must act as if it never came.
            message, estimate = dirty.agents[2].step(bad(sample[2]), {})
            assert estimate is None
            assert message.stamp_ns == sample[2].stamp_ns       # it repeats its last data
    for a in GRAPH.agents:
        assert numbers(dirty_out[a]) == numbers(clean_out[a])
        assert not math.isnan(clean_out[a].inertia) and not math.isnan(clean_out[a].mass)   # every stage ran
    assert dirty_out[2].rejected_samples == 1
    assert clean_out[2].rejected_samples == 0


def test_graph_and_agent_list_must_match():
    with pytest.raises(GraphError, match="do not match"):
        NetworkRunner(GRAPH, PARAMS, agent_ids=[1, 2, 3])
    with pytest.raises(GraphError, match="num_agents"):
        NetworkRunner(GRAPH, EstimatorParams(num_agents=5))


def test_non_finite_neighbour_message_is_rejected():
    net = NetworkRunner(GRAPH, PARAMS)
    samples = agent_samples(simulated("rospo_ideal"))[:3]
    net.step(samples[0])
    poisoned = dataclasses.replace(net.messages[1], flow=(math.nan,) * 9)
    _, estimate = net.agents[2].step(samples[1][2], {1: poisoned, 3: net.messages[3]})
    assert estimate.rejected_messages == 1


def test_a_robot_outside_the_graph_is_taken_in_only_if_it_lists_this_one():
    """A message from a robot that is not a neighbour: one that lists this robot among its
    neighbours is a robot that joined (an edge from now on, and n one more); any other is
    rejected and counted."""
    net = NetworkRunner(GRAPH, PARAMS)
    samples = agent_samples(simulated("rospo_ideal"))[:3]
    net.step(samples[0])
    theirs = net.messages[2]
    stranger = dataclasses.replace(theirs, agent_id=9, edge_ids=(3,), edge_z=(math.nan, math.nan), edge_lag=(1,))
    _, estimate = net.agents[1].step(samples[1][1], {2: theirs, 9: stranger})
    assert estimate.rejected_messages == 1 and net.agents[1].neighbors == (2,) and estimate.team_size == 4
    joiner = dataclasses.replace(stranger, sample=1, edge_ids=(1,))
    _, estimate = net.agents[1].step(samples[2][1], {9: joiner})
    assert estimate.rejected_messages == 1 and net.agents[1].neighbors == (2, 9) and estimate.team_size == 5
    assert net.agents[1].joined_neighbors == 1


def test_lone_rejected_first_sample_says_no_data():
    net = NetworkRunner(GRAPH, PARAMS)
    message, estimate = net.agents[1].step(Measurement(10, (math.nan, 0.0), (0.0, 0.0)), {})
    assert estimate is None and message.stamp_ns == 0


def test_a_wrong_friction_model_does_not_poison_the_network():
    """Forced to fit no friction on the frictional platform, the fits are off; the messages
    must stay finite so neighbours keep accepting them and the kinematic stages stay right."""
    import numpy as np
    traj = simulated("rospo_noisy")
    params = EstimatorParams(num_agents=4, rotation_friction="none", mass_friction="none", agreement=False)
    net = NetworkRunner(GRAPH, params)
    results = net.run(agent_samples(traj))
    for a in GRAPH.agents:
        assert results[-1][a].rejected_messages == 0
        omega = np.array([r[a].omega for r in results[-3000:]])
        assert np.sqrt(np.mean((omega - traj.omega[-3000:]) ** 2)) < 0.05
    assert all(math.isfinite(v) for m in net.messages.values() for v in m.flow)


@pytest.mark.parametrize("field, value", [
    ("flow", (math.inf,) + (0.0,) * 32), ("flow", (1e308, 1e308) + (0.0,) * 31),
    ("velocity", (math.nan, 0.0)), ("centroid", (0.0, -math.inf)),
    ("edge_z", (math.inf, -math.inf)), ("omega", -math.inf), ("com", (math.inf, 0.0)), ("com_std", -1.0),
    ("com_std", math.inf), ("com_age", -1)])
def test_message_checks(field, value):
    from rospo_estimator.core.messages import ExchangeMessage
    ok = ExchangeMessage(1, 0, 10, 1, (0.0, 0.0), (0.0, 0.0), math.nan, (2,), (math.nan, math.nan), (0.0,) * 33)
    assert ok.problem() is None
    assert dataclasses.replace(ok, **{field: value}).problem() is not None


def test_degradation_is_reported_once_a_period_and_only_while_it_lasts():
    from rospo_estimator.core.degradation import DegradationMonitor
    from rospo_estimator.core.messages import Estimate
    nan2 = (math.nan, math.nan)

    def estimate(missed=0, lost=0, stale=0):
        return Estimate(agent_id=3, sample=0, stamp_ns=1, mass=math.nan, inertia=math.nan, z_i=nan2, z_c=nan2,
                        omega=math.nan, v_c=nan2, stages_ready=0, rejected_samples=0, rejected_messages=0,
                        missed_samples=missed, lost_messages=lost, stale_neighbors=stale)

    monitor = DegradationMonitor(3, period=1.0)
    assert monitor.update(estimate(), 0.0) is None
    assert monitor.update(estimate(missed=5), 0.5) is None            # within the period: quiet
    line = monitor.update(estimate(missed=7, lost=2), 1.0)
    assert line == "agent 3: degraded over the last 1.0 s: 7 input samples missed, 2 neighbour messages lost"
    assert monitor.update(estimate(missed=7, lost=2), 2.0) is None     # nothing new: quiet again
    assert "1 neighbour(s) silent" in monitor.update(estimate(missed=7, lost=2, stale=1), 3.0)
