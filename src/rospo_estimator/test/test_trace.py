"""A live run's timing replayed in one process (trace.py), and what such replays found: a few
stalled messages must not slow the team's consensus for the rest of the run."""
import math

import pytest

from scenarios import simulated
from rospo_estimator.core.arrival_lag import ArrivalLag
from rospo_estimator.core.graph import Graph
from rospo_estimator.core.network import LiveNetwork
from rospo_estimator.core.params import EstimatorParams
from rospo_estimator.sim.inputs import agent_samples
from rospo_estimator.trace import TraceError, TracedStep, read_trace, replay, trace_line


class _Recording:
    """An agent that writes its steps as the agent node does under ROSPO_TRACE."""

    def __init__(self, agent, lines):
        self.agent, self.lines = agent, lines
        self.neighbors = agent.neighbors

    def step(self, sample, inbox):
        self.lines.append(trace_line(sample, inbox))
        return self.agent.step(sample, inbox)


def _setup(name="rospo_noisy", seconds=None):
    traj = simulated(name)
    graph = Graph.build(range(1, 5), traj.scenario.edges)
    params = EstimatorParams(num_agents=4, sample_time=1 / traj.scenario.rate_hz)
    samples = agent_samples(traj)
    if seconds is not None:
        samples = samples[:int(seconds * traj.scenario.rate_hz)]
    return traj, graph, params, samples


def test_a_traced_live_run_replays_to_the_same_estimates_bit_for_bit(tmp_path):
    _, graph, params, samples = _setup()
    net = LiveNetwork(graph, params, seed=3, max_delay=3, input_loss=0.02)
    lines = {a: [] for a in graph.agents}
    net.agents = {a: _Recording(agent, lines[a]) for a, agent in net.agents.items()}
    live = net.run(samples)
    traces = {}
    for a, text in lines.items():
        (tmp_path / f"agent_{a}.trace").write_text("".join(text))
        traces[a] = read_trace(tmp_path / f"agent_{a}.trace")
    again = replay(traces, graph, params)
    for a in graph.agents:
        expected = [r[a] for r in live if r[a] is not None]
        got = [e for e in again[a] if e is not None]
        assert len(got) == len(expected) > 0.9 * len(samples)
        assert repr(got) == repr(expected), a            # repr of a float is exact, NaN included
    assert any(not math.isnan(e.inertia) for e in got)       # the comparison covers fitted values


def test_a_trace_that_is_not_causal_or_not_a_trace_is_refused(tmp_path):
    _, graph, params, samples = _setup(seconds=0.1)
    first = samples[0]
    waits = {a: [TracedStep(first[a], {j: (5,) for j in graph.neighbors(a)})] for a in graph.agents}
    with pytest.raises(TraceError, match="not causal"):
        replay(waits, graph, params)
    (tmp_path / "agent_1.trace").write_text("12 0.1 x\n")
    with pytest.raises(TraceError, match="agent_1.trace:1"):
        read_trace(tmp_path / "agent_1.trace")
    line = trace_line(first[1], {})
    (tmp_path / "agent_2.trace").write_text(line + line[:20])      # killed while writing
    assert [step.sample for step in read_trace(tmp_path / "agent_2.trace")] == [first[1]]


def test_the_arrival_lag_ignores_a_stall_and_follows_a_delay_that_lasts():
    lag = ArrivalLag(window=400)
    for k in range(2000):
        lag.add(40 if k % 400 == 0 else 1)          # one message 40 samples late every 2 s
        assert lag.value == 1
    for _ in range(30):                             # a delay of 20 samples from now on
        lag.add(20)
    assert lag.value == 20
    for _ in range(400):
        lag.add(20)
    assert lag.value == 20
    for _ in range(400):                            # the delay is gone: 2 s later, so is the lag
        lag.add(1)
    assert lag.value == 1


def test_robots_whose_messages_stall_now_and_then_still_fit_the_load():
    """Replayed from a trace in which robot 2's messages stall for 40 samples (0.4 s at 100 Hz)
    every 5 s and then come all at once, as a process taken off the CPU sends them. Live runs
    of 6 robots at 200 Hz looked like this; holding the largest lag seen cut the consensus gain
    to a few per cent for the rest of the run, and every robot fitted z_C 2-4 std off."""
    traj, graph, params, samples = _setup("rospo_ideal")
    rate = traj.scenario.rate_hz
    period, stall = int(5 * rate), 40
    traces = {a: [] for a in graph.agents}
    for k, sample in enumerate(samples):
        for a in graph.agents:
            handed = {}
            for j in graph.neighbors(a):
                if j == 2 and 0 < k % period <= stall and k > period:
                    continue                                   # held back
                if j == 2 and k % period == stall + 1 and k > period:
                    handed[j] = tuple(range(k - stall - 1, k))  # all at once
                elif k > 0:
                    handed[j] = (k - 1,)
            traces[a].append(TracedStep(sample[a], handed))
    out = replay(traces, graph, params)
    z_c_size = traj.scenario.com_offset
    for a in graph.agents:
        last = [e for e in out[a] if e is not None][-1]
        assert abs(last.inertia / traj.scenario.inertia - 1) < 0.01, (a, last.inertia)
        assert abs(last.mass / traj.scenario.mass - 1) < 0.01, (a, last.mass)
        assert math.dist(last.z_c, traj.z_c[len(samples) - 1]) < 0.2 * z_c_size, (a, last.z_c)


def test_a_gone_neighbours_inputs_are_traced_and_read_back(tmp_path):
    """A robot standing for a gone neighbour is handed its inputs (AgentEstimator.step's
    `kept`): the trace line carries them, so that the replay hands them over too."""
    from rospo_estimator.core.messages import Measurement
    from rospo_estimator.trace import read_trace, trace_line
    own = Measurement(20_000_000, (0.1, -0.2), (1.5, 2.5), 0.25)
    gone = Measurement(20_000_000, (0.3, 0.4), (-1.0, 1e-17), -0.5)
    path = tmp_path / "agent_1.trace"
    path.write_text(trace_line(own, {}, {2: gone}) + trace_line(own, {}))
    first, second = read_trace(path)
    assert first.sample == own and first.kept == {2: gone} and first.handed == {}
    assert second.kept == {}
