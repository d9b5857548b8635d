"""Platform and graph files (interfaces.md section 2): loaded strictly, with one-line errors."""
import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import yaml

from rospo_estimator.core.graph import Graph, GraphError


class ConfigError(ValueError):
    """A platform or graph file that cannot be used as it is."""


@dataclass(frozen=True)
class Platform:
    name: str
    thrust_coefficient: float            # N per (rad/s)^2
    turrets: tuple[str, ...]
    servo_offsets: tuple[float, ...]
    reference_mass: float | None = None     # evaluation only
    reference_inertia: float | None = None
    mavlink: "MavlinkMap | None" = None
    # Limits of the way back (interfaces.md section 6): rotor speed, rad/s; servo angle, rad.
    rotor_speed_max: float = math.inf
    servo_range: tuple[float, float] | None = None


@dataclass(frozen=True)
class MavlinkMap:
    """Where each turret's rotor and servo are in the MAVLink stream (interfaces.md section 4)."""
    esc: tuple[int, ...]               # ESC number, 1-based: 1-4 in ESC_TELEMETRY_1_TO_4, 5-8 in _5_TO_8
    servo_channel: tuple[int, ...]     # SERVO_OUTPUT_RAW servo<N>_raw, 1-16
    servo_pwm_zero: tuple[float, ...]  # us at servo angle 0
    servo_rad_per_us: tuple[float, ...]
    # Commands (the bridge's way back) go out as RC_CHANNELS_OVERRIDE: each turret's servo on
    # its servo_channel (the calibration above, inverted) and its rotor on motor_channel, PWM
    # linear in the rotor speed from motor_pwm_min (stopped) to motor_pwm_max (rotor_speed_max).
    motor_channel: tuple[int, ...] = ()
    motor_pwm_min: float = 1000.0
    motor_pwm_max: float = 2000.0


def _mavlink_map(path, section, n: int) -> MavlinkMap:
    _check_keys(f"{path}: platform.mavlink", section, {"esc", "servo_channel", "servo_pwm_zero", "servo_rad_per_us",
                                                      "motor_channel", "motor_pwm_min", "motor_pwm_max"})
    try:
        m = MavlinkMap(tuple(int(v) for v in section["esc"]), tuple(int(v) for v in section["servo_channel"]),
                       tuple(float(v) for v in section["servo_pwm_zero"]),
                       tuple(float(v) for v in section["servo_rad_per_us"]),
                       tuple(int(v) for v in section.get("motor_channel", ())),
                       float(section.get("motor_pwm_min", 1000.0)), float(section.get("motor_pwm_max", 2000.0)))
    except KeyError as exc:
        raise ConfigError(f"{path}: platform.mavlink needs '{exc.args[0]}'") from None
    if m.motor_channel and len(m.motor_channel) != n:
        raise ConfigError(f"{path}: platform.mavlink.motor_channel has {len(m.motor_channel)} entries for {n} turrets")
    if not all(1 <= c <= 18 for c in m.motor_channel):
        raise ConfigError(f"{path}: platform.mavlink.motor_channel must be 1..18, got {list(m.motor_channel)}")
    if not m.motor_pwm_max > m.motor_pwm_min:
        raise ConfigError(f"{path}: platform.mavlink.motor_pwm_max must exceed motor_pwm_min")
    for name in ("esc", "servo_channel", "servo_pwm_zero", "servo_rad_per_us"):
        if len(getattr(m, name)) != n:
            raise ConfigError(f"{path}: platform.mavlink.{name} has {len(getattr(m, name))} entries for {n} turrets")
    if not all(1 <= e <= 8 for e in m.esc):
        raise ConfigError(f"{path}: platform.mavlink.esc must be 1..8, got {list(m.esc)}")
    if not all(1 <= c <= 16 for c in m.servo_channel):
        raise ConfigError(f"{path}: platform.mavlink.servo_channel must be 1..16, got {list(m.servo_channel)}")
    return m


def _load(path) -> dict:
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ConfigError(f"{path}: no such file") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML ({str(exc).splitlines()[0]})") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{path}: expected a mapping at the top")
    return data


def _check_keys(where: str, section: dict, allowed: set[str]) -> None:
    unknown = sorted(set(section) - allowed)
    if unknown:
        raise ConfigError(f"{where}: unknown key(s) {unknown}; allowed: {sorted(allowed)}")


def load_platform(path) -> Platform:
    data = _load(path)
    if "platform" not in data:
        raise ConfigError(f"{path}: no 'platform' section")
    p = data["platform"]
    _check_keys(f"{path}: platform", p, {"name", "thrust_coefficient", "turrets", "servo_offsets", "mavlink",
                                         "rotor_speed_max", "servo_range"})
    try:
        turrets = tuple(str(t) for t in p["turrets"])
        k = float(p["thrust_coefficient"])
    except KeyError as exc:
        raise ConfigError(f"{path}: platform needs '{exc.args[0]}'") from None
    if not turrets:
        raise ConfigError(f"{path}: platform lists no turrets")
    if not k > 0:
        raise ConfigError(f"{path}: thrust_coefficient must be positive, got {k}")
    offsets = tuple(float(o) for o in p.get("servo_offsets", [0.0] * len(turrets)))
    if len(offsets) != len(turrets):
        raise ConfigError(f"{path}: {len(offsets)} servo_offsets for {len(turrets)} turrets")
    ref = data.get("reference") or {}
    _check_keys(f"{path}: reference", ref, {"mass", "inertia"})
    mav = _mavlink_map(path, p["mavlink"], len(turrets)) if p.get("mavlink") else None
    rotor_max = float(p.get("rotor_speed_max", math.inf))
    if not rotor_max > 0:
        raise ConfigError(f"{path}: rotor_speed_max must be positive, got {rotor_max}")
    servo_range = None
    if p.get("servo_range") is not None:
        try:
            lo, hi = (float(v) for v in p["servo_range"])
        except (TypeError, ValueError):
            raise ConfigError(f"{path}: servo_range must be [min, max] in rad, got {p['servo_range']!r}") from None
        if not -math.pi <= lo < hi <= math.pi:
            raise ConfigError(f"{path}: servo_range must satisfy -pi <= min < max <= pi, got [{lo}, {hi}]")
        servo_range = (lo, hi)
    if mav is not None and mav.motor_channel and not math.isfinite(rotor_max):
        raise ConfigError(f"{path}: platform.mavlink.motor_channel needs rotor_speed_max (the speed at motor_pwm_max)")
    return Platform(str(p.get("name", "rospo")), k, turrets, offsets, ref.get("mass"), ref.get("inertia"), mav,
                    rotor_max, servo_range)


def load_graph(path) -> Graph:
    data = _load(path)
    if "graph" not in data:
        raise ConfigError(f"{path}: no 'graph' section")
    g = data["graph"]
    _check_keys(f"{path}: graph", g, {"agents", "edges"})
    try:
        return Graph.build(g.get("agents", []), g.get("edges", []))
    except GraphError as exc:
        raise ConfigError(f"{path}: {exc}") from None


def platform_yaml(platform: Platform) -> str:
    doc = {"platform": {"name": platform.name, "thrust_coefficient": platform.thrust_coefficient,
                        "turrets": list(platform.turrets), "servo_offsets": list(platform.servo_offsets)}}
    if math.isfinite(platform.rotor_speed_max):
        doc["platform"]["rotor_speed_max"] = float(platform.rotor_speed_max)
    if platform.servo_range is not None:
        doc["platform"]["servo_range"] = list(platform.servo_range)
    if platform.mavlink is not None:
        doc["platform"]["mavlink"] = {k: list(v) if isinstance(v, tuple) else v
                                      for k, v in dataclasses.asdict(platform.mavlink).items()}
    if platform.reference_mass is not None:
        doc["reference"] = {"mass": platform.reference_mass, "inertia": platform.reference_inertia}
    return yaml.safe_dump(doc, sort_keys=False)


def graph_yaml(graph: Graph) -> str:
    return yaml.safe_dump({"graph": {"agents": list(graph.agents), "edges": [list(e) for e in graph.edges]}},
                          sort_keys=False, default_flow_style=None)
