"""Start the bridge and one agent process per robot, as `ros2 run` would, from a graph file.

scripts/rospo uses this where ros2 launch is not installed; launch/rospo.launch.py builds the
same commands for a full ROS 2 install.
"""
import os
import signal
import subprocess
from dataclasses import dataclass, field
from pathlib import Path


@dataclass
class NodeSpec:
    name: str
    package: str
    executable: str
    parameters: dict = field(default_factory=dict)
    params_file: str | None = None
    remaps: dict = field(default_factory=dict)         # topic -> topic, as -r from:=to

    def ros_args(self) -> list[str]:
        args = ["--ros-args", "-r", f"__node:={self.name}"]
        for source, target in self.remaps.items():
            args += ["-r", f"{source}:={target}"]
        for key, value in self.parameters.items():
            args += ["-p", f"{key}:={_ros_value(value)}"]
        if self.params_file:
            args += ["--params-file", str(self.params_file)]
        return args


def _ros_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(_ros_value(v) for v in value) + "]"
    return str(value)


def node_specs(graph, platform_file, mode: str, sample_time: float, params_file=None) -> list[NodeSpec]:
    """The bridge and an agent per graph node: agent k drives turret k."""
    specs = [NodeSpec("bridge", "rospo_estimator", "bridge",
                      {"platform_file": str(platform_file), "mode": mode})]
    for agent in graph.agents:
        specs.append(NodeSpec(f"agent_{agent}", "rospo_estimator", "agent",
                              {"agent_id": agent, "neighbors": list(graph.neighbors(agent)),
                               "num_agents": len(graph.agents), "mode": mode, "sample_time": sample_time},
                              params_file))
    return specs


def resolve_parameters(specs, params_file, overrides: dict, directory) -> None:
    """Each agent spec's parameters as its node is to read them, written to one file per node
    (directory/<name>.yaml) and passed alone: the params file's sections that match the node
    (rospo_estimator.io.params.ParamsFile, as `offline` reads them), then the launcher's
    own (agent_id, neighbors, num_agents, mode, sample_time: from the graph and the data), then
    `overrides` (--param). Passed as `-p` beside the file, the command line lost to the file:
    rcl files -p values under the /** section, which the file's /** then updates (rclpy 7.1.6)."""
    import yaml

    from rospo_estimator.io.params import ParamsFile
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    given = ParamsFile(params_file) if params_file else None
    for spec in specs:
        if not spec.name.startswith("agent_"):
            continue
        merged = given.parameters_for(f"/{spec.name}") if given else {}
        merged.update(spec.parameters)
        merged.update(overrides)
        path = directory / f"{spec.name}.yaml"
        path.write_text(yaml.safe_dump({"/**": {"ros__parameters": merged}}, sort_keys=False))
        spec.parameters, spec.params_file = {}, str(path)


def executable_path(spec: NodeSpec) -> Path:
    """Where `ros2 run` looks: <prefix>/lib/<package>/<executable> on AMENT_PREFIX_PATH."""
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        candidate = Path(prefix) / "lib" / spec.package / spec.executable
        if prefix and candidate.exists():
            return candidate
    raise FileNotFoundError(f"no executable {spec.package}/{spec.executable} on AMENT_PREFIX_PATH (run scripts/setup)")


class Launched:
    """Running node processes; each one's output goes to log_dir/<name>.log."""

    def __init__(self, specs, log_dir, env=None):
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        full_env = dict(os.environ)
        full_env.update(env or {})
        full_env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        self._env = full_env
        self.specs = {spec.name: spec for spec in specs}
        self.procs: dict[str, subprocess.Popen] = {}
        for spec in specs:
            self._start(spec, "w")

    def _start(self, spec: NodeSpec, mode: str) -> None:
        with open(self.log_dir / f"{spec.name}.log", mode) as log:
            self.procs[spec.name] = subprocess.Popen([str(executable_path(spec)), *spec.ros_args()], stdout=log,
                                                     stderr=subprocess.STDOUT, env=self._env,
                                                     start_new_session=True)

    def dead(self) -> dict[str, int]:
        return {name: p.returncode for name, p in self.procs.items() if p.poll() is not None}

    def cpu_seconds(self) -> dict[str, float]:
        ticks = os.sysconf("SC_CLK_TCK")
        out = {}
        for name, p in self.procs.items():
            try:
                fields = Path(f"/proc/{p.pid}/stat").read_text().rsplit(")", 1)[1].split()
                out[name] = (int(fields[11]) + int(fields[12])) / ticks
            except (OSError, IndexError):
                pass
        return out

    def peak_rss_mb(self) -> dict[str, float]:
        """Each running process's peak resident memory so far (VmHWM), MB."""
        peaks = {name: resident_peak_mb(p.pid) for name, p in self.procs.items()}
        return {name: mb for name, mb in peaks.items() if mb is not None}

    def kill(self, name: str) -> None:
        p = self.procs[name]
        if p.poll() is None:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()

    def start(self, spec: NodeSpec) -> None:
        """Start one more node (a robot that joins mid-run)."""
        self.specs[spec.name] = spec
        self._start(spec, "w")

    def restart(self, name: str) -> None:
        """Kill a node and start it again with the same command: it comes back with nothing
        of what it had (its log goes on in the same file)."""
        self.kill(name)
        self._start(self.specs[name], "a")

    def stop(self, grace: float = 5.0) -> None:
        for p in self.procs.values():
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGINT)
        for p in self.procs.values():
            try:
                p.wait(timeout=grace)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()

    def last_line(self, name: str) -> str:
        lines = (self.log_dir / f"{name}.log").read_text(errors="replace").strip().splitlines()
        return lines[-1] if lines else ""


def resident_peak_mb(pid: int | str = "self") -> float | None:
    """A process's peak resident memory so far, MB (VmHWM; None where /proc cannot say). Not
    ru_maxrss, which Linux carries across exec: a process started by a 500 MB one reports 500 MB
    before it allocates anything."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024
    except (OSError, IndexError, ValueError):
        pass
    return None
