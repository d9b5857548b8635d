"""n robots in one process over a connected undirected graph: the reference for the ROS graph.

It passes exactly what the ROS graph passes and with the same timing: when robot i handles
sample k it holds, from each neighbour, the message that neighbour sent after sample k-1.
"""
from collections.abc import Iterable, Mapping, Sequence

from rospo_estimator.core.agent import AgentEstimator
from rospo_estimator.core.graph import Graph, GraphError
from rospo_estimator.core.messages import Estimate, ExchangeMessage, Measurement
from rospo_estimator.core.params import EstimatorParams


class NetworkRunner:
    def __init__(self, graph: Graph, params: EstimatorParams, agent_ids: Sequence[int] | None = None,
                 agent_params: Mapping[int, EstimatorParams] | None = None):
        """agent_params: a robot's own parameters where they differ from `params` (a params
        file's section for one agent node, as each node reads it)."""
        if agent_ids is not None and sorted(agent_ids) != sorted(graph.agents):
            raise GraphError(f"agents {sorted(agent_ids)} do not match the graph's agents {sorted(graph.agents)}")
        if params.num_agents != len(graph.agents):
            raise GraphError(f"num_agents is {params.num_agents} but the graph has {len(graph.agents)} agents")
        self.graph = graph
        self.params = params
        self.agent_params = dict(agent_params or {})
        self.agents = {a: AgentEstimator(a, graph.neighbors(a), self.params_of(a)) for a in graph.agents}
        self._outbox: dict[int, ExchangeMessage] = {}
        self.dead: set[int] = set()
        self._joined: dict[int, tuple[int, ...]] = {}    # per robot: those outside the graph that list it

    def join(self, agent_id: int, neighbors: Sequence[int]) -> None:
        """A robot outside the graph file starts (added mid-run), with these neighbours and the
        same parameters (num_agents too: it counts itself in). Its neighbours hear it from its
        first message on, as agent nodes do once it announces itself."""
        agent_id = int(agent_id)
        if agent_id in self.agents:
            raise GraphError(f"agent {agent_id} is already in the team")
        missing = sorted(set(neighbors) - set(self.agents))
        if missing:
            raise GraphError(f"agent {agent_id} lists neighbours {missing} that are not in the team")
        self.agents[agent_id] = AgentEstimator(agent_id, neighbors, self.params_of(agent_id))
        for j in neighbors:
            self._joined[j] = (*self._joined.get(j, ()), agent_id)

    def kill(self, agent_id: int) -> None:
        """Robot agent_id's estimator stops, as a killed process does: it steps and sends no more."""
        self.dead.add(agent_id)
        self._outbox.pop(agent_id, None)

    def params_of(self, agent_id: int) -> EstimatorParams:
        return self.agent_params.get(agent_id, self.params)

    def restart(self, agent_id: int) -> None:
        """Robot agent_id starts again from nothing, as a process that was killed and started
        again does: everything it had estimated, and its running sums, are lost."""
        self.agents[agent_id] = AgentEstimator(agent_id, _restart_neighbors(self, agent_id), self.params_of(agent_id))
        self._outbox.pop(agent_id, None)
        self.dead.discard(agent_id)

    def step(self, measurements: dict[int, Measurement]) -> dict[int, Estimate | None]:
        """Every robot handles its sample k; messages become visible to neighbours at k+1."""
        outbox = {}
        estimates = {}
        for a, agent in self.agents.items():
            if a in self.dead:
                estimates[a] = None
                continue
            inbox = {j: self._outbox[j] for j in agent.neighbors if j in self._outbox}
            for j in self._joined.get(a, ()):
                if j in self._outbox:
                    inbox[j] = self._outbox[j]
            # A killed robot's platform runs on: its inputs still come, for whoever stands for it.
            kept = {j: measurements[j] for j in agent.keeping if j in measurements} if agent.keeping else None
            message, estimate = agent.step(measurements[a], inbox, kept)
            outbox[a] = message
            estimates[a] = estimate
        self._outbox = outbox
        return estimates

    def run(self, samples: Iterable[dict[int, Measurement]]) -> list[dict[int, Estimate | None]]:
        return [self.step(m) for m in samples]

    @property
    def messages(self) -> dict[int, ExchangeMessage]:
        return dict(self._outbox)


class LiveNetwork:
    """The live mode's semantics in one process, reproducibly: each message reaches each
    neighbour after a random delay of min_delay..max_delay samples or not at all, robots step in a
    random order, and each gets every message that arrived since its last step. Like a DDS
    reader, a link never delivers an older message after a newer one. With input_loss, each
    robot's input sample is lost with that probability (a bridge that fell behind, a dropped
    mocap frame): that robot does not step at that sample."""

    def __init__(self, graph: Graph, params: EstimatorParams, seed: int = 0, max_delay: int = 2,
                 loss: float = 0.0, input_loss: float = 0.0, min_delay: int = 0):
        import random
        if not 0 <= min_delay <= max_delay:
            raise ValueError(f"delays must satisfy 0 <= min_delay <= max_delay, got {min_delay}, {max_delay}")
        self.rng = random.Random(seed)
        self.graph, self.max_delay, self.loss, self.input_loss = graph, max_delay, loss, input_loss
        self.min_delay = min_delay
        self.params = params
        self.agents = {a: AgentEstimator(a, graph.neighbors(a), params) for a in graph.agents}
        self._in_flight: list[tuple[int, int, int, ExchangeMessage]] = []   # (due, seq, to, message)
        self._seq = 0
        self._k = 0
        self._link_due: dict[tuple[int, int], int] = {}

    def step(self, measurements: dict[int, Measurement]) -> dict[int, Estimate | None]:
        order = list(self.agents)
        self.rng.shuffle(order)
        estimates = {}
        for a in order:
            if self.input_loss and self.rng.random() < self.input_loss:
                estimates[a] = None
                continue
            due = sorted(m for m in self._in_flight if m[0] <= self._k and m[2] == a)
            self._in_flight = [m for m in self._in_flight if not (m[0] <= self._k and m[2] == a)]
            inbox: dict[int, list[ExchangeMessage]] = {}
            for _, _, _, msg in due:
                inbox.setdefault(msg.agent_id, []).append(msg)
            message, estimates[a] = self.agents[a].step(measurements[a], inbox)
            for j in self.agents[a].neighbors:
                if self.rng.random() >= self.loss:
                    self._seq += 1
                    due = max(self._k + self._delay(), self._link_due.get((a, j), 0))
                    self._link_due[(a, j)] = due
                    self._in_flight.append((due, self._seq, j, message))
        self._k += 1
        return estimates

    def _delay(self) -> int:
        """A message's delay, in samples (a subclass can make it follow the sample, self._k)."""
        return self.rng.randint(self.min_delay, self.max_delay)

    def join(self, agent_id: int, neighbors: Sequence[int]) -> None:
        """As NetworkRunner.join: its messages go to the neighbours it lists, who then list it."""
        if agent_id in self.agents:
            raise GraphError(f"agent {agent_id} is already in the team")
        self.agents[agent_id] = AgentEstimator(agent_id, neighbors, self.params)

    def restart(self, agent_id: int) -> None:
        """As NetworkRunner.restart; what it had sent and is still in flight arrives."""
        self.agents[agent_id] = AgentEstimator(agent_id, _restart_neighbors(self, agent_id), self.params)

    def run(self, samples: Iterable[dict[int, Measurement]]) -> list[dict[int, Estimate | None]]:
        return [self.step(m) for m in samples]


def _restart_neighbors(net, agent_id: int) -> tuple[int, ...]:
    """Whom a restarted robot lists: its graph file's neighbours, or, for one that joined (in
    no graph file), those it was started with."""
    return net.graph.neighbors(agent_id) if agent_id in net.graph.agents else net.agents[agent_id].neighbors
