"""What the launch files start, as plain data, so that a test can check it where ros2 launch is
not installed. The launch files only turn these NodeSpecs into launch_ros Node actions."""
import yaml

from .launcher import NodeSpec, node_specs

# (name, default or None if required, description) of each launch file's arguments.
ROSPO_ARGUMENTS = (
    ("graph_file", None, "graph YAML: agents and undirected edges, connected "
                         "(example: rospo_bringup/config/rospo_graph.yaml)"),
    ("platform_file", None, "platform YAML: thrust coefficient, turrets, servo offsets, optional MAVLink map "
                            "(example: rospo_bringup/config/rospo_platform.yaml)"),
    ("mode", "live", "live (each sample as it completes) or lockstep (deterministic, waits for every input)"),
    ("params_file", "", "ROS 2 params file of estimator parameters (defaults: rospo_bringup/config/estimator.yaml)"),
    ("sample_time", "0.01", "input sample time, s"),
    ("source", "topics", "the bridge's input: topics (the experiment topics, from the robots or a bag player) or "
                         "replay (one RecordedBatch a sample, as scripts/rospo play --use-running-bridge sends them)"),
)
AGENT_ARGUMENTS = (
    ("agent_id", None, "this robot's id in the graph; it drives turret <agent_id>"),
    ("neighbors", None, "its graph neighbours' ids, e.g. [1,3]"),
    ("num_agents", None, "the number of robots in the team"),
    ("mode", "live", "live (each sample as it completes) or lockstep (deterministic, waits for every input)"),
    ("sample_time", "0.0", "input sample time, s; 0 takes it from the input stamps"),
    ("params_file", "", "ROS 2 params file of estimator parameters (defaults: rospo_bringup/config/estimator.yaml)"),
)

CLOSED_LOOP_ARGUMENTS = (
    ("scenario", "rospo_noisy", "the simulated platform: rospo_ideal, rospo_noisy, rospo_payload, or gen_SEED "
                                "(a member of the randomized family)"),
    ("noise", "", "with gen_SEED: none, lab or heavy (default: the member's own)"),
    ("duration", "200.0", "s; the reference rests for the first 60 % (the robots identify the load), then steps"),
    ("mode", "lockstep", "lockstep (the simulator waits for the commands of each sample) or live (real time)"),
    ("out_dir", "", "where platform.yaml, graph.yaml and truth.npz go (default: a new directory in /tmp)"),
)


class LaunchArgumentError(ValueError):
    """A launch argument that cannot be turned into the nodes' parameters."""


def rospo_nodes(graph_file: str, platform_file: str, mode: str = "live", sample_time: str = "0.01",
                params_file: str = "", source: str = "topics") -> list[NodeSpec]:
    """The bridge and one agent per node of the graph file; bad files fail here, in one line."""
    from rospo_estimator.io.files import load_graph, load_platform
    if source not in ("topics", "replay"):
        raise LaunchArgumentError(f"source must be topics or replay, got {source!r} (a MAVLink bridge: "
                                  f"ros2 run rospo_estimator bridge with -p source:=mavlink)")
    load_platform(platform_file)
    specs = node_specs(load_graph(graph_file), platform_file, mode, _float("sample_time", sample_time),
                       params_file or None)
    if source != "topics":
        specs[0].parameters["source"] = source
    return specs


def agent_nodes(agent_id: str, neighbors: str, num_agents: str, mode: str = "live", sample_time: str = "0.0",
                params_file: str = "") -> list[NodeSpec]:
    """One robot's agent, for running each robot on its own computer."""
    try:
        ident, count = int(agent_id), int(num_agents)
        near = yaml.safe_load(neighbors) if isinstance(neighbors, str) else neighbors
        near = [int(j) for j in near]
    except (TypeError, ValueError, yaml.YAMLError):
        raise LaunchArgumentError(f"agent_id and num_agents must be integers and neighbors a list like [1,3]; "
                                  f"got agent_id:={agent_id} neighbors:={neighbors} num_agents:={num_agents}") from None
    return [NodeSpec(f"agent_{ident}", "rospo_estimator", "agent",
                     {"agent_id": ident, "neighbors": near, "num_agents": count, "mode": mode,
                      "sample_time": _float("sample_time", sample_time)}, params_file or None)]


def closed_loop_nodes(scenario: str = "rospo_noisy", noise: str = "", duration: str = "200.0", mode: str = "lockstep",
                      out_dir: str = "") -> list[NodeSpec]:
    """platform_sim, the bridge and one agent per robot with control on: the graph of
    `scripts/rospo closed-loop` (which adds the recorder and the scoring)."""
    import tempfile
    from pathlib import Path

    from rospo_estimator import closed_loop as cl
    from rospo_estimator.cli.closed_loop import closed_loop_specs
    from rospo_estimator.sim.generator import by_name
    if mode not in ("lockstep", "live"):
        raise LaunchArgumentError(f"mode must be lockstep or live, got {mode!r}")
    try:
        sc = by_name(scenario, noise or None).with_(duration=_float("duration", duration))
    except ValueError as exc:
        raise LaunchArgumentError(str(exc)) from None
    out = Path(out_dir) if out_dir else Path(tempfile.mkdtemp(prefix="rospo-closed-loop-"))
    out.mkdir(parents=True, exist_ok=True)
    limits = cl.limits_for(sc)
    return closed_loop_specs(sc, out, mode, cl.excitation_for(sc, limits["rotor_speed_max"]), limits)


def _float(name: str, text) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        raise LaunchArgumentError(f"{name} must be a number, got {text!r}") from None
