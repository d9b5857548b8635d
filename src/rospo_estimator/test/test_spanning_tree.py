"""core/spanning_tree.py on its own: robots passing messages late, out of order and lost, and the
totals every robot ends up with against the exact sum of what each one contributed."""
import random

import pytest

from rospo_estimator.core.graph import Graph
from rospo_estimator.core.spanning_tree import NO_DEPTH, SpanningTreeTotals

TS = 10_000_000          # 100 Hz, ns


class _Message:
    """What the tree reads of an Exchange."""

    def __init__(self, sender, tree, root):
        self.sender, self.root, self.stamp = sender, root, tree._newest_own
        self.parent, self.depth, self.through = tree.parent, tree.depth, tree.through
        self.up_count, self.entries = tree.fields(self.stamp)


def _contribution(agent, stamp):
    r = random.Random(agent * 1_000_003 + stamp // TS)
    return (r.uniform(-5, 5), r.uniform(-5, 5), r.uniform(-1, 1), 1.0)


def _run(graph, steps, max_delay, loss, seed, dies=None, redundancy=3):
    """Every robot steps once per sample; each message reaches each neighbour 1 to max_delay
    samples later (in random order), or never. dies: (robot, sample) from which it is silent."""
    r = random.Random(seed)
    trees = {a: SpanningTreeTotals(a, redundancy, 200 * TS, 15 * TS) for a in graph.agents}
    newest = {a: {} for a in graph.agents}           # per robot: per neighbour, its newest message
    in_flight = []                                   # (due sample, receiver, message)
    for k in range(steps):
        stamp = (k + 1) * TS
        alive = [a for a in graph.agents if dies is None or a != dies[0] or k < dies[1]]
        due = [m for m in in_flight if m[0] <= k]
        in_flight = [m for m in in_flight if m[0] > k]
        r.shuffle(due)
        for _, receiver, msg in due:
            if receiver not in alive:
                continue
            trees[receiver].receive(msg.sender, msg.parent, msg.through, msg.stamp, msg.up_count, msg.entries)
            if msg.sender not in newest[receiver] or msg.stamp > newest[receiver][msg.sender].stamp:
                newest[receiver][msg.sender] = msg
        root = min(alive) if dies is not None and k >= dies[1] + 30 else min(graph.agents)
        for a in alive:
            heard = [m for j, m in newest[a].items() if dies is None or j != dies[0] or k < dies[1] + 30]
            trees[a].step(stamp, _contribution(a, stamp), root, [(m.sender, m.root, m.depth, m.parent) for m in heard])
            msg = _Message(a, trees[a], root)
            for j in graph.neighbors(a):
                if r.random() >= loss:
                    in_flight.append((k + r.randint(1, max_delay), j, msg))
    return trees


@pytest.mark.parametrize("max_delay, loss", [(1, 0.0), (11, 0.1)], ids=["lockstep-like", "late-and-lost"])
def test_every_robots_totals_are_the_exact_sums_of_the_teams_contributions(max_delay, loss):
    """A path of seven (the deepest tree): every total any robot holds equals the sum of the
    seven contributions of its stamp, counts seven, and each robot holds nearly every stamp,
    messages up to 11 samples late, in any order, 10 % lost."""
    graph = Graph.build(range(1, 8), [(a, a + 1) for a in range(1, 7)])
    steps = 600
    trees = _run(graph, steps, max_delay, loss, seed=2)
    for a, tree in trees.items():
        stamps = sorted(tree.totals)
        assert stamps, a
        for stamp in stamps:
            expected = [sum(_contribution(j, stamp)[i] for j in graph.agents) for i in range(3)]
            got = tree.total(stamp, 7)
            assert got is not None and all(abs(g - e) < 1e-9 for g, e in zip(got, expected)), (a, stamp)
        # It holds nearly every stamp it keeps, up to the tree's delay (six hops up and six
        # down, and a patience for out of order ones) before the end.
        settled = (steps - 12 * max_delay - 15) * TS
        held = [s for s in stamps if s <= settled]
        assert len(held) > 0.97 * len(range(stamps[0], settled + 1, TS)), (a, len(held))
        assert stamps[-1] > settled, (a, stamps[-1])
    depths = sorted(t.depth for t in trees.values())
    assert depths == list(range(7)) and trees[1].parent == 0 and trees[7].parent == 6


def test_a_robot_that_dies_reshapes_the_tree_and_no_total_counts_it_wrongly():
    """Robot 1, the root of a ring of six, goes silent at sample 200; from 30 samples later the
    others take robot 2 for the root. No total ever counts a robot that did not contribute to
    it: each one counting six is the sum of the six, and after the death the survivors' totals
    count five and are the sum of the five."""
    graph = Graph.build(range(1, 7), [(1, 2), (2, 3), (3, 4), (4, 5), (5, 6), (6, 1)])
    trees = _run(graph, 500, 3, 0.05, seed=4, dies=(1, 200))
    for a in range(2, 7):
        tree = trees[a]
        assert tree.root == 2 and tree.depth < NO_DEPTH
        late = [s for s in tree.totals if s > 300 * TS]
        assert len(late) > 100, a
        for stamp, (fx, fy, tau, count) in tree.totals.items():
            members = range(1, 7) if round(count) == 6 else range(2, 7)
            assert round(count) in (5, 6), (a, stamp, count)
            expected = [sum(_contribution(j, stamp)[i] for j in members) for i in range(3)]
            assert all(abs(g - e) < 1e-9 for g, e in zip((fx, fy, tau), expected)), (a, stamp, count)
        assert all(round(tree.totals[s][3]) == 5 for s in late)
        assert tree.total(late[-1], 6) is None and tree.total(late[-1], 5) is not None
