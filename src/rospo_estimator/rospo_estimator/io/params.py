"""Estimator parameters from the command line and from ROS-style params files."""
import dataclasses
import math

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


def params_file_overrides(path) -> dict:
    """The `ros__parameters` of every node in a ROS 2 params file that names estimator fields.

    num_agents and sample_time are left out: they come from the graph and from the data."""
    data = yaml.safe_load(open(path)) or {}
    out = {}
    for node in data.values():
        for name, value in ((node or {}).get("ros__parameters") or {}).items():
            if name in EstimatorParams.names() and name not in ("num_agents", "sample_time"):
                out[name] = coerce(name, value)
    return out
