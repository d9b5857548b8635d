"""n robots in one process over a connected undirected graph: the reference for the ROS graph.

It passes exactly what the ROS graph passes and with the same timing: when robot i handles
sample k it holds, from each neighbour, the message that neighbour sent after sample k-1.
"""
from collections.abc import Iterable, Sequence

from .agent import AgentEstimator
from .graph import Graph, GraphError
from .messages import Estimate, ExchangeMessage, Measurement
from .params import EstimatorParams


class NetworkRunner:
    def __init__(self, graph: Graph, params: EstimatorParams, agent_ids: Sequence[int] | None = None):
        if agent_ids is not None and sorted(agent_ids) != sorted(graph.agents):
            raise GraphError(f"agents {sorted(agent_ids)} do not match the graph's agents {sorted(graph.agents)}")
        if params.num_agents != len(graph.agents):
            raise GraphError(f"num_agents is {params.num_agents} but the graph has {len(graph.agents)} agents")
        self.graph = graph
        self.agents = {a: AgentEstimator(a, graph.neighbors(a), params) for a in graph.agents}
        self._outbox: dict[int, ExchangeMessage] = {}

    def step(self, measurements: dict[int, Measurement]) -> dict[int, Estimate | None]:
        """Every robot handles its sample k; messages become visible to neighbours at k+1."""
        outbox = {}
        estimates = {}
        for a, agent in self.agents.items():
            inbox = {j: self._outbox[j] for j in agent.neighbors if j in self._outbox}
            message, estimate = agent.step(measurements[a], inbox)
            outbox[a] = message
            estimates[a] = estimate
        self._outbox = outbox
        return estimates

    def run(self, samples: Iterable[dict[int, Measurement]]) -> list[dict[int, Estimate | None]]:
        return [self.step(m) for m in samples]

    @property
    def messages(self) -> dict[int, ExchangeMessage]:
        return dict(self._outbox)
