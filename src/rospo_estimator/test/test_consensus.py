"""Stages 5, 7 and 8: the sums the consensus algorithms must keep, and what they converge to."""
import math
import random

import pytest

from rospo_estimator.core.average_consensus import AverageConsensus
from rospo_estimator.core.centroid import CentroidConsensus, agreed_edge
from rospo_estimator.core.graph import Graph, metropolis_weight

GRAPH = Graph.build([1, 2, 3, 4, 5], [[1, 2], [2, 3], [3, 4], [4, 5], [2, 5]])


def weight(a, b):
    return metropolis_weight(GRAPH.degree(a), GRAPH.degree(b))


def run_average(order, references, steps, drop=None):
    nodes = {a: AverageConsensus(1, order) for a in GRAPH.agents}
    seen = {(a, j): [0.0] * order for a in GRAPH.agents for j in GRAPH.neighbors(a)}
    for k in range(steps):
        sent = {a: list(n.flow) for a, n in nodes.items()}
        for a, node in nodes.items():
            flows = []
            for j in GRAPH.neighbors(a):
                if drop is None or not drop(k, a, j):
                    seen[(a, j)] = sent[j]
                flows.append((weight(a, j), seen[(a, j)]))
            node.step([references(k, a)], flows)
    return nodes


@pytest.mark.parametrize("order", [1, 2, 3])
def test_average_consensus_keeps_the_sum_and_tracks_the_mean(order):
    refs = lambda k, a: math.sin(0.01 * k * a) + a  # noqa: E731
    nodes = run_average(order, refs, 400)
    total = sum(n.value[0] for n in nodes.values())
    assert total == pytest.approx(sum(refs(399, a) for a in GRAPH.agents), abs=1e-9)
    mean = sum(refs(399, a) for a in GRAPH.agents) / 5
    for n in nodes.values():
        assert n.value[0] == pytest.approx(mean, abs=0.05 / order)


def test_higher_order_tracks_a_moving_mean_better():
    refs = lambda k, a: 3.0 * math.sin(0.02 * k + a)  # noqa: E731
    worst = []
    for order in (1, 2, 3):
        nodes = {a: AverageConsensus(1, order) for a in GRAPH.agents}
        errors = []
        for k in range(2000):
            sent = {a: list(n.flow) for a, n in nodes.items()}
            for a, node in nodes.items():
                node.step([refs(k, a)], [(weight(a, j), sent[j]) for j in GRAPH.neighbors(a)])
            mean = sum(refs(k, a) for a in GRAPH.agents) / 5
            if k >= 1000:
                errors.append(max(abs(n.value[0] - mean) for n in nodes.values()))
        worst.append(max(errors))
    # Each stage divides the tracking error by about 1 / (frequency * mixing time).
    assert worst[0] > 5 * worst[1] > 25 * worst[2]


def test_leading_channels_run_their_own_stages_and_the_others_are_untouched():
    """Channel 0 runs four stages, channel 1 two: channel 1 is bit for bit a two-stage
    consensus of its own, channel 0 keeps its sum and tracks better than with two."""
    refs = lambda k, a: 3.0 * math.sin(0.02 * k + a)  # noqa: E731
    mixed = {a: AverageConsensus(2, 2, leading=1, leading_order=4) for a in GRAPH.agents}
    plain = {a: AverageConsensus(1, 2) for a in GRAPH.agents}
    assert len(mixed[1].flow) == 2 * 2 + 2
    worst = {"mixed": 0.0, "plain": 0.0}
    for k in range(2000):
        sent = {a: list(n.flow) for a, n in mixed.items()}
        sent_plain = {a: list(n.flow) for a, n in plain.items()}
        for a in GRAPH.agents:
            mixed[a].step([refs(k, a), refs(k, a)], [(weight(a, j), sent[j]) for j in GRAPH.neighbors(a)])
            plain[a].step([refs(k, a)], [(weight(a, j), sent_plain[j]) for j in GRAPH.neighbors(a)])
            assert mixed[a].value[1] == plain[a].value[0]
        mean = sum(refs(k, a) for a in GRAPH.agents) / 5
        if k >= 1000:
            worst["mixed"] = max(worst["mixed"], max(abs(n.value[0] - mean) for n in mixed.values()))
            worst["plain"] = max(worst["plain"], max(abs(n.value[0] - mean) for n in plain.values()))
    assert sum(n.value[0] for n in mixed.values()) == pytest.approx(5 * mean, abs=1e-9)
    assert worst["mixed"] < worst["plain"] / 10


def test_lost_messages_only_delay_the_sum():
    rng = random.Random(4)
    refs = lambda k, a: float(a)  # noqa: E731
    nodes = run_average(2, refs, 600, drop=lambda k, a, j: k < 300 and rng.random() < 0.3)
    for n in nodes.values():
        assert n.value[0] == pytest.approx(3.0, abs=1e-3)


def test_centroid_sum_stays_zero_and_converges_to_the_truth():
    rng = random.Random(1)
    p = {a: (rng.uniform(-1, 1), rng.uniform(-1, 1)) for a in GRAPH.agents}
    g = tuple(sum(v[i] for v in p.values()) / 5 for i in (0, 1))
    nodes = {a: CentroidConsensus(0.01, rotate_with_rate=False) for a in GRAPH.agents}
    for _ in range(400):
        values = {a: n.value for a, n in nodes.items()}
        # Each end's own, noisy estimate of its edge vector, as it sent it.
        sent = {(a, j): (p[a][0] - p[j][0] + rng.gauss(0, 0.01), p[a][1] - p[j][1] + rng.gauss(0, 0.01))
                for a in GRAPH.agents for j in GRAPH.neighbors(a)}
        for a, node in nodes.items():
            terms = [(weight(a, j), (values[j][0] - values[a][0], values[j][1] - values[a][1]),
                      agreed_edge(sent[(a, j)], sent[(j, a)], 0.0, 0.0)) for j in GRAPH.neighbors(a)]
            node.step(terms, 0.0)
        # The noisy edge estimates differ at the two ends, yet the agreed values keep the sum.
        assert abs(sum(n.value[0] for n in nodes.values())) < 1e-9
    for a, node in nodes.items():
        assert math.dist(node.value, (p[a][0] - g[0], p[a][1] - g[1])) < 0.02


@pytest.mark.parametrize("delay", [1, 10])
def test_centroid_sum_stays_zero_when_the_pairs_are_old(delay):
    """Both ends take z_j - z_i from the same old pair of states (sample k - delay), and scale
    the step for the delay: the sum stays zero and the states converge. With the current z_i
    against a z_j that old instead, the corrections of the two ends no longer cancel (the sum
    moved by centimetres within seconds at 10 samples)."""
    rng = random.Random(2)
    p = {a: (rng.uniform(-1, 1), rng.uniform(-1, 1)) for a in GRAPH.agents}
    g = tuple(sum(v[i] for v in p.values()) / 5 for i in (0, 1))
    nodes = {a: CentroidConsensus(0.01, rotate_with_rate=False) for a in GRAPH.agents}
    history = [{a: n.value for a, n in nodes.items()}]
    scale = 1.0 if delay <= 1 else 0.6 * math.pi / (2 * delay - 1)
    for k in range(3000):
        old = history[max(0, len(history) - delay)]
        sent = {(a, j): (p[a][0] - p[j][0] + rng.gauss(0, 0.01), p[a][1] - p[j][1] + rng.gauss(0, 0.01))
                for a in GRAPH.agents for j in GRAPH.neighbors(a)}
        for a, node in nodes.items():
            node.step([(scale * weight(a, j), (old[j][0] - old[a][0], old[j][1] - old[a][1]),
                        agreed_edge(sent[(a, j)], sent[(j, a)], 0.0, 0.0)) for j in GRAPH.neighbors(a)], 0.0)
        history.append({a: n.value for a, n in nodes.items()})
        assert abs(sum(n.value[0] for n in nodes.values())) < 1e-9
        assert abs(sum(n.value[1] for n in nodes.values())) < 1e-9
    for a, node in nodes.items():
        assert math.dist(node.value, (p[a][0] - g[0], p[a][1] - g[1])) < 0.02
