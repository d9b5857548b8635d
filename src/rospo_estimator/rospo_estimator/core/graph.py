"""The communication graph: validation and Metropolis weights (Xiao, Boyd, Lall 2005)."""
from dataclasses import dataclass


class GraphError(ValueError):
    """A graph that cannot carry the estimator (not connected, malformed, mismatched)."""


@dataclass(frozen=True)
class Graph:
    agents: tuple[int, ...]
    edges: tuple[tuple[int, int], ...]

    @classmethod
    def build(cls, agents, edges) -> "Graph":
        agents = tuple(int(a) for a in agents)
        if not agents:
            raise GraphError("graph has no agents")
        if len(set(agents)) != len(agents):
            raise GraphError(f"graph lists an agent twice: {list(agents)}")
        known = set(agents)
        seen = set()
        clean = []
        for edge in edges:
            if len(edge) != 2:
                raise GraphError(f"edge {edge!r} does not join two agents")
            a, b = int(edge[0]), int(edge[1])
            if a == b:
                raise GraphError(f"edge [{a}, {b}] joins an agent to itself")
            for end in (a, b):
                if end not in known:
                    raise GraphError(f"edge [{a}, {b}] names agent {end}, which is not in agents")
            key = (min(a, b), max(a, b))
            if key in seen:
                raise GraphError(f"edge [{a}, {b}] is listed twice")
            seen.add(key)
            clean.append(key)
        graph = cls(agents, tuple(clean))
        graph._check_connected()
        return graph

    def neighbors(self, agent: int) -> tuple[int, ...]:
        out = []
        for a, b in self.edges:
            if a == agent:
                out.append(b)
            elif b == agent:
                out.append(a)
        return tuple(sorted(out))

    def degree(self, agent: int) -> int:
        return len(self.neighbors(agent))

    def _check_connected(self) -> None:
        start = self.agents[0]
        reached = {start}
        frontier = [start]
        while frontier:
            node = frontier.pop()
            for other in self.neighbors(node):
                if other not in reached:
                    reached.add(other)
                    frontier.append(other)
        missing = sorted(set(self.agents) - reached)
        if missing:
            raise GraphError(f"graph is not connected: agents {missing} cannot be reached from agent {start}")


def metropolis_weight(degree_i: int, degree_j: int) -> float:
    """W_ij on an edge: symmetric, so every consensus below keeps its sum."""
    return 1.0 / (1.0 + max(degree_i, degree_j))
