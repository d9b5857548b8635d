"""What an agent says while its inputs degrade: once per period, one line, only while it lasts.

Live, inputs get lost (a bridge that falls behind), neighbours' messages come late or not at
all, a neighbour goes silent. The estimator copes (core/agent.py) and counts it in every
Estimate; a user watching a terminal must hear about it too, without a line per sample.
"""
from dataclasses import dataclass

from rospo_estimator.core.messages import Estimate

_COUNTERS = (("missed_samples", "input samples missed"), ("rejected_samples", "input samples rejected"),
             ("lost_messages", "neighbour messages lost"), ("late_messages", "late"),
             ("rejected_messages", "rejected"))


@dataclass
class _Snapshot:
    at: float
    counts: tuple[int, ...]


class DegradationMonitor:
    def __init__(self, agent_id: int, period: float = 1.0):
        self.agent_id = agent_id
        self.period = period
        self._last: _Snapshot | None = None
        self.reports = 0

    def update(self, estimate: Estimate, now: float) -> str | None:
        """A line to log if, over the period ending now (seconds, any clock), something was
        lost, late or rejected, or a neighbour is silent; else None."""
        counts = tuple(getattr(estimate, name) for name, _ in _COUNTERS)
        last = self._last
        if last is None:
            self._last = _Snapshot(now, counts)
            return None
        if now - last.at < self.period:
            return None
        self._last = _Snapshot(now, counts)
        deltas = [(label, c - c0) for (_, label), c, c0 in zip(_COUNTERS, counts, last.counts) if c > c0]
        if not deltas and not estimate.stale_neighbors:
            return None
        self.reports += 1
        parts = [f"{d} {label}" for label, d in deltas]
        if estimate.stale_neighbors:
            parts.append(f"{estimate.stale_neighbors} neighbour(s) silent (the team's fits pause)")
        return f"agent {self.agent_id}: degraded over the last {now - last.at:.1f} s: {', '.join(parts)}"
