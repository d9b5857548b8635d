"""A live run's timing, replayed in one process: the agents' step traces (ROSPO_TRACE=DIR on the
agent nodes) give each robot's input samples and, per step, which neighbour messages it was
handed. The cores are deterministic, so stepping them again in any order that respects those
hand-overs gives back every estimate of the live run, which can then be examined in process.
"""
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path

from rospo_estimator.core.agent import AgentEstimator
from rospo_estimator.core.graph import Graph
from rospo_estimator.core.messages import Estimate, ExchangeMessage, Measurement
from rospo_estimator.core.params import EstimatorParams


@dataclass(frozen=True)
class TracedStep:
    sample: Measurement
    handed: dict[int, tuple[int, ...]]     # per neighbour, the samples of its messages, in order
    kept: dict[int, Measurement] = field(default_factory=dict)   # gone neighbours' inputs handed


class TraceError(ValueError):
    pass


def _fields(sample: Measurement) -> list[str]:
    return [str(sample.stamp_ns), *(repr(v) for v in (*sample.velocity, *sample.force, sample.torque))]


def trace_line(sample: Measurement, inbox: Mapping, kept: Mapping[int, Measurement] | None = None) -> str:
    """One step as the agent node writes it: the sample, then per neighbour the samples of the
    messages it was handed (a message or a list of them), then the input samples of the gone
    neighbours it stands for that it was handed (AgentEstimator.step's `kept`)."""
    handed = " ".join(f"{j}:" + ",".join(str(m.sample) for m in (got if isinstance(got, (list, tuple)) else [got]))
                      for j, got in inbox.items() if got)
    line = " ".join(_fields(sample)) + f" | {handed}"
    if kept:
        line += " # " + " ".join(f"{j}=" + ",".join(_fields(m)) for j, m in kept.items())
    return line + "\n"


def _measurement(fields) -> Measurement:
    stamp, vx, vy, fx, fy, tz = fields
    return Measurement(int(stamp), (float(vx), float(vy)), (float(fx), float(fy)), float(tz))


def read_trace(path) -> list[TracedStep]:
    """A process that was killed can leave its last line cut off: a line without its newline
    is dropped (it is written before the step it describes is taken)."""
    text = Path(path).read_text()
    if text and not text.endswith("\n"):
        text = text[:text.rfind("\n") + 1]
    steps = []
    for number, line in enumerate(text.splitlines(), 1):
        try:
            head, _, tail = line.partition("|")
            tail, _, kept_part = tail.partition("#")
            handed = {}
            for item in tail.split():
                j, _, samples = item.partition(":")
                handed[int(j)] = tuple(int(s) for s in samples.split(","))
            kept = {}
            for item in kept_part.split():
                j, _, fields = item.partition("=")
                kept[int(j)] = _measurement(fields.split(","))
            steps.append(TracedStep(_measurement(head.split()), handed, kept))
        except ValueError as exc:
            raise TraceError(f"{path}:{number}: not a step trace line ({exc})") from None
    return steps


def read_traces(directory) -> dict[int, list[TracedStep]]:
    traces = {}
    for path in sorted(Path(directory).glob("agent_*.trace")):
        traces[int(path.stem.split("_")[1])] = read_trace(path)
    if not traces:
        raise TraceError(f"{directory}: no agent_<i>.trace files")
    return traces


def replay(traces: Mapping[int, list[TracedStep]], graph: Graph, params: EstimatorParams,
           agents: Mapping[int, AgentEstimator] | None = None) -> dict[int, list[Estimate | None]]:
    """Every traced step again, each robot handed the same messages; returns each robot's
    estimates in step order. A step waits until the messages it was handed have been sent."""
    agents = dict(agents) if agents is not None else {
        a: AgentEstimator(a, graph.neighbors(a), params) for a in traces}
    sent: dict[int, dict[int, ExchangeMessage]] = {a: {} for a in traces}
    done = {a: 0 for a in traces}
    out: dict[int, list[Estimate | None]] = {a: [] for a in traces}
    remaining = sum(len(t) for t in traces.values())
    while remaining:
        progressed = False
        for a, steps in traces.items():
            while done[a] < len(steps):
                step = steps[done[a]]
                if any(j not in sent or (step.handed[j] and step.handed[j][-1] not in sent[j])
                       for j in step.handed):
                    break
                inbox = {j: [sent[j][s] for s in samples] for j, samples in step.handed.items()}
                message, estimate = agents[a].step(step.sample, inbox, step.kept or None)
                sent[a][message.sample] = message
                out[a].append(estimate)
                done[a] += 1
                remaining -= 1
                progressed = True
        if not progressed:
            stuck = {a: done[a] for a in traces if done[a] < len(traces[a])}
            raise TraceError(f"the traces are not causal: robots {stuck} wait for messages never sent")
    return out
