import pytest

from rospo_estimator.core.graph import Graph, GraphError, metropolis_weight


def test_path_graph_neighbours_and_weights():
    g = Graph.build([1, 2, 3, 4], [[1, 2], [2, 3], [3, 4]])
    assert g.neighbors(2) == (1, 3)
    assert g.degree(1) == 1
    w = {a: sum(metropolis_weight(g.degree(a), g.degree(j)) for j in g.neighbors(a)) for a in g.agents}
    assert all(0.0 < total < 1.0 for total in w.values())
    assert metropolis_weight(1, 2) == metropolis_weight(2, 1) == pytest.approx(1 / 3)


@pytest.mark.parametrize("agents, edges, words", [
    ([1, 2, 3, 4], [[1, 2], [3, 4]], "not connected"),
    ([1, 2, 3], [[1, 2], [2, 5]], "not in agents"),
    ([1, 2], [[1, 1]], "itself"),
    ([1, 2], [[1, 2], [2, 1]], "twice"),
    ([1, 1, 2], [[1, 2]], "twice"),
    ([], [], "no agents"),
])
def test_bad_graphs_are_refused(agents, edges, words):
    with pytest.raises(GraphError, match=words):
        Graph.build(agents, edges)
