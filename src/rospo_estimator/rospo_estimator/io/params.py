"""Estimator parameters from the command line and from ROS-style params files."""
import dataclasses
import math
import re

import yaml

from rospo_estimator.core.params import EstimatorParams


def coerce(name: str, text):
    fields = {f.name: f for f in dataclasses.fields(EstimatorParams)}
    if name not in fields:
        raise ValueError(f"unknown estimator parameter {name!r}; known: {', '.join(sorted(fields))}")
    kind = fields[name].type
    kind = {"int": int, "float": float, "bool": bool, "str": str}.get(kind, kind) if isinstance(kind, str) else kind
    if isinstance(text, str):
        if kind is bool:
            if text.lower() not in ("true", "false", "1", "0"):
                raise ValueError(f"parameter {name} takes true or false, got {text!r}")
            return text.lower() in ("true", "1")
        if kind is float and text.lower() in ("inf", "infinity"):
            return math.inf
    return kind(text)


def parse_overrides(pairs) -> dict:
    out = {}
    for pair in pairs or ():
        if "=" not in pair:
            raise ValueError(f"--param takes name=value, got {pair!r}")
        name, value = pair.split("=", 1)
        out[name.strip()] = coerce(name.strip(), value.strip())
    return out


def params_file_overrides(source, node: str = "/**") -> dict:
    """The estimator fields a ROS 2 params file (a path, or a ParamsFile read already) gives the
    node `node` (ParamsFile.parameters_for; the default, the sections meant for every node).

    num_agents and sample_time are left out: they come from the graph and from the data."""
    given = ParamsFile.of(source).parameters_for(node)
    return {name: coerce(name, value) for name, value in given.items()
            if name in EstimatorParams.names() and name not in ("num_agents", "sample_time")}


# What an agent node declares besides the estimator's and the control law's fields
# (nodes/agent.py), and what every rclpy node has: test_params_files checks it against a node.
AGENT_NODE_EXTRA = ("agent_id", "neighbors", "num_agents", "mode", "sample_time", "estimate_rate", "control",
                    "use_sim_time", "start_type_description_service")


def agent_node_parameters() -> frozenset:
    from rospo_estimator.core.control import ControlParams
    return frozenset((*EstimatorParams.names(), *(f.name for f in dataclasses.fields(ControlParams)),
                      *AGENT_NODE_EXTRA))


def undeclared_in_agent_sections(source, agents) -> list[str]:
    """One line per parameter that a section meant for one agent's node (no wildcard in its
    name) sets and the agent node does not declare: rclpy ignores those without a word, so a
    misspelt name there would change nothing, silently."""
    known = agent_node_parameters()
    params_file = ParamsFile.of(source)
    lines = []
    for name, params in params_file.sections:
        if "*" in name or not any(_matches(name, f"/agent_{a}") for a in agents):
            continue
        for key in params:
            if key not in known:
                lines.append(f"{params_file.path}: {name} sets {key!r}, which the agent node does not declare (ignored)")
    return lines


class ParamsFile:
    """A ROS 2 params file, read and checked once: its ros__parameters sections in file order,
    each as (node name, flat parameters)."""

    def __init__(self, path):
        self.path = path
        try:
            data = yaml.safe_load(open(path))
        except yaml.YAMLError as exc:
            raise ValueError(f"{path}: not YAML ({str(exc).splitlines()[0]})") from None
        if data is not None and not isinstance(data, dict):
            raise ValueError(f"{path}: a params file maps node names to ros__parameters")
        self.sections = list(_sections(data or {}, ""))
        for name, _ in self.sections:
            bad = [part for part in name.split("/")[1:] if part not in ("*", "**") and not re.fullmatch(r"\w+", part)]
            if bad:     # as rcl refuses it
                raise ValueError(f"{path}: node name {name!r}: a name is letters, digits and '_', or * or **")

    @classmethod
    def of(cls, source) -> "ParamsFile":
        return source if isinstance(source, cls) else cls(source)

    def parameters_for(self, node: str) -> dict:
        """The parameters this file gives the node of fully qualified name `node` (/agent_3),
        as rcl resolves them: every section whose name matches it (its own name, with or
        without the leading slash, nested namespaces, the wildcards * for one name and ** for
        any), in the order the file lists them, a later section's value winning (rclpy 7.1.6
        does so: `agent_3` then `/**` gives agent_3 the wildcard's value). `node` "/**": only
        the sections meant for every node (/**, /*: rospo's nodes have no namespace)."""
        out: dict = {}
        for name, params in self.sections:
            if all(part in ("*", "**") for part in name.split("/")[1:]) or (node != "/**" and _matches(name, node)):
                out.update(params)
        return out


def node_parameters(path, node: str) -> dict:
    """ParamsFile(path).parameters_for(node)."""
    return ParamsFile(path).parameters_for(node)


def _sections(data: dict, prefix: str):
    """(node name, its flat parameters) of each ros__parameters section, in file order."""
    for key, value in data.items():
        name = f"{prefix.rstrip('/')}/{str(key).strip('/')}" if prefix or not str(key).startswith("/") else str(key)
        if not isinstance(value, dict):
            continue
        if "ros__parameters" in value:
            yield name, _flat(value.get("ros__parameters") or {}, "")
        yield from _sections({k: v for k, v in value.items() if k != "ros__parameters"}, name)


def _flat(params: dict, prefix: str) -> dict:
    """Nested parameter names joined by dots, as ROS 2 names them."""
    out = {}
    for key, value in params.items():
        if isinstance(value, dict):
            out.update(_flat(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def _matches(pattern: str, node: str) -> bool:
    """A section name against a fully qualified node name: * one name, ** any number."""
    regex = "".join(".*" if part == "**" else "[^/]*" if part == "*" else re.escape(part)
                    for part in re.split(r"(\*\*|\*)", pattern))
    return re.fullmatch(regex.replace("/.*", "(/.*)?") if "**" in pattern else regex, node) is not None
