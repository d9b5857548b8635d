"""Experiments on disk: a bag of section 1, its platform and graph files, and (simulated) truth.

Reading resamples every stream onto the stamps of the first turret's twist, each robot taking
the newest value of every other stream at or before that stamp, as the bridge does live.
"""
import math
from collections import deque
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rospo_estimator.io import bags
from rospo_estimator.io.bridge_core import BridgeCore, Stream, rotor_joint, servo_joint, yaw_from_quaternion
from rospo_estimator.core.graph import Graph
from rospo_estimator.core.messages import Measurement
from rospo_estimator.io.files import Platform, graph_yaml, platform_yaml


class ExperimentError(ValueError):
    """A bag that does not hold the experiment its platform file describes."""


@dataclass
class Experiment:
    samples: list[dict[int, Measurement]]
    stamps_ns: np.ndarray
    platform_yaw: np.ndarray
    platform_position: np.ndarray
    platform_twist: np.ndarray        # (N, 3): vx, vy, omega as motion capture measured them
    turret_positions: np.ndarray      # (N, n, 2)


def required_topics(platform: Platform) -> list[str]:
    topics = [bags.JOINT_STATES, bags.PLATFORM_POSE, bags.PLATFORM_TWIST]
    for t in platform.turrets:
        topics += [bags.turret_pose(t), bags.turret_twist(t)]
    return topics


def check_bag(path, platform: Platform) -> None:
    """One-line errors for a bag that cannot be played with this platform file."""
    path = Path(path)
    if not path.exists():
        raise ExperimentError(f"{path}: no such bag")
    try:
        topics = bags.bag_topics(path)
    except Exception as exc:                       # rosbags raises several types
        raise ExperimentError(f"{path}: not a readable rosbag2 ({exc})") from None
    missing = [t for t in required_topics(platform) if t not in topics]
    if missing:
        raise ExperimentError(f"{path}: lacks topic(s) {', '.join(missing)} required by platform turrets "
                              f"{list(platform.turrets)}")
    names = set()
    for _, _, msg in bags.read_messages(path, [bags.JOINT_STATES]):
        names.update(msg.name)
        break
    absent = [j for t in platform.turrets for j in (rotor_joint(t), servo_joint(t)) if j not in names]
    if absent:
        raise ExperimentError(f"{path}: joint_states lacks joint(s) {', '.join(absent)} of the platform's turrets")


@dataclass
class ExperimentSample:
    """One grid stamp: what each agent gets, and the motion capture of the same stamp."""
    stamp_ns: int
    measurements: dict[int, Measurement]
    platform_yaw: float
    platform_position: tuple[float, float]
    platform_twist: tuple[float, float, float]       # vx, vy, omega
    turret_positions: tuple[tuple[float, float], ...]


def _check_agents(platform: Platform, graph: Graph) -> None:
    if len(graph.agents) != len(platform.turrets) or sorted(graph.agents) != list(range(1, len(platform.turrets) + 1)):
        raise ExperimentError(f"graph agents {list(graph.agents)} do not match the platform's "
                              f"{len(platform.turrets)} turrets (agent k drives turret k)")


def iter_experiment(path, platform: Platform, graph: Graph) -> Iterator[ExperimentSample]:
    """The bag as the bridge sees it in lockstep, one sample at a time, in stamp order: the
    same resampling, the same arithmetic. Memory stays flat in the bag's length (each stream
    keeps only what a later stamp can still need)."""
    check_bag(path, platform)
    _check_agents(platform, graph)
    bridge = BridgeCore(platform.thrust_coefficient, platform.turrets, platform.servo_offsets, lockstep=True)
    twist_index = {bags.turret_twist(t): i for i, t in enumerate(platform.turrets)}
    pose_index = {bags.turret_pose(t): i for i, t in enumerate(platform.turrets)}
    platform_pose, platform_yaw, platform_twist = Stream(), Stream(), Stream()
    turret_pos = [Stream() for _ in platform.turrets]
    mocap = (platform_pose, platform_yaw, platform_twist, *turret_pos)
    nan2, nan3 = (math.nan, math.nan), (math.nan,) * 3
    pending: deque = deque()

    def sample(stamp: int, rows) -> ExperimentSample:
        yaw = platform_yaw.at(stamp)
        out = ExperimentSample(stamp, {a: Measurement(stamp, v, f, 0.0) for a, (v, f) in enumerate(rows, start=1)},
                               math.nan if yaw is None else yaw, platform_pose.at(stamp) or nan2,
                               platform_twist.at(stamp) or nan3, tuple(tp.at(stamp) or nan2 for tp in turret_pos))
        for stream in mocap:
            stream.forget_before(stamp)
        return out

    for topic, _, msg in bags.read_messages(path, set(required_topics(platform))):
        ns = bags.stamp_ns(msg.header)
        if topic == bags.JOINT_STATES:
            bridge.joint_state(ns, msg.name, msg.position, msg.velocity)
        elif topic == bags.PLATFORM_POSE:
            p, q = msg.pose.position, msg.pose.orientation
            bridge.platform_pose(ns, q.x, q.y, q.z, q.w)
            platform_pose.add(ns, (p.x, p.y))
            platform_yaw.add(ns, yaw_from_quaternion(q.x, q.y, q.z, q.w))
        elif topic == bags.PLATFORM_TWIST:
            platform_twist.add(ns, (msg.twist.linear.x, msg.twist.linear.y, msg.twist.angular.z))
        elif topic in twist_index:
            bridge.turret_twist(twist_index[topic], ns, msg.twist.linear.x, msg.twist.linear.y)
        else:
            p = msg.pose.position
            turret_pos[pose_index[topic]].add(ns, (p.x, p.y))
        pending.extend(bridge.resolve())
        # A bag may write the motion capture of a stamp after the turrets' twists: wait for it.
        while pending and all(s.reached(pending[0][0]) for s in mocap):
            yield sample(*pending.popleft())
    pending.extend(bridge.resolve(flush=True))
    while pending:
        yield sample(*pending.popleft())


def read_experiment(path, platform: Platform, graph: Graph) -> Experiment:
    """The whole bag in memory (iter_experiment streams it): for short experiments and tests."""
    rows = list(iter_experiment(path, platform, graph))
    return Experiment([r.measurements for r in rows], np.array([r.stamp_ns for r in rows], dtype=np.int64),
                      np.array([r.platform_yaw for r in rows]), np.array([r.platform_position for r in rows]),
                      np.array([r.platform_twist for r in rows]), np.array([r.turret_positions for r in rows]))


def grid_count(path, platform: Platform) -> int:
    """Samples the bag holds (messages on the grid topic, from its metadata: no reading)."""
    return bags.message_counts(path).get(bags.turret_twist(platform.turrets[0]), 0)


def sample_time(path, platform: Platform, samples: int = 200) -> float:
    """Median spacing of the first grid stamps, s (reads only those)."""
    stamps = []
    for _, _, msg in bags.read_messages(path, {bags.turret_twist(platform.turrets[0])}):
        stamps.append(bags.stamp_ns(msg.header))
        if len(stamps) > samples:
            break
    if len(stamps) < 2:
        raise ExperimentError(f"{path}: the experiment has fewer than two samples")
    return float(np.median(np.diff(stamps))) * 1e-9


# -- writing a simulated experiment -----------------------------------------------------------

EPOCH_NS = 1_700_000_000 * 1_000_000_000    # stamps start here, like a real clock


def _quaternion(store, yaw: float):
    Q = store.types["geometry_msgs/msg/Quaternion"]
    return Q(x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))


def write_setup(sc, out: Path, rotor_speed_max: float = math.inf) -> Graph:
    """A scenario's out/platform.yaml (turret_1..n, the reference m and J, the rotor limit if
    any) and out/graph.yaml; returns the graph."""
    n = sc.num_turrets
    turrets = tuple(f"turret_{i}" for i in range(1, n + 1))
    platform = Platform(sc.name, sc.thrust_coefficient, turrets, (0.0,) * n, sc.mass, sc.inertia,
                        rotor_speed_max=rotor_speed_max)
    (out / "platform.yaml").write_text(platform_yaml(platform))
    graph = Graph.build(range(1, n + 1), sc.edges)
    (out / "graph.yaml").write_text(graph_yaml(graph))
    return graph


def write_experiment(traj, out_dir, compress: bool = True) -> Path:
    """A simulated Trajectory as out_dir/{bag/, platform.yaml, graph.yaml, truth.npz}; returns the bag path."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    sc = traj.scenario
    n = sc.num_turrets
    turrets = [f"turret_{i}" for i in range(1, n + 1)]
    write_setup(sc, out)
    m = traj.measured
    stamps = traj.stamps_ns + EPOCH_NS
    np.savez_compressed(out / "truth.npz", stamps_ns=stamps, v_c=traj.v_c, omega=traj.omega, f_i=traj.f_i,
                        z_i=traj.z_i, z_c=traj.z_c, mass=sc.mass, inertia=sc.inertia)
    bag_path = out / "bag"
    with bags.BagWriter(bag_path, compress=compress) as w:
        st = w.store
        T = st.types
        Pose, Point, PoseStamped = T["geometry_msgs/msg/Pose"], T["geometry_msgs/msg/Point"], T[bags.POSE]
        Twist, Vector3, TwistStamped = T["geometry_msgs/msg/Twist"], T["geometry_msgs/msg/Vector3"], T[bags.TWIST]
        JointState = T[bags.JOINT_STATE]
        names = [j for t in turrets for j in (rotor_joint(t), servo_joint(t))]
        for k, ns in enumerate(stamps):
            ns = int(ns)
            pos = np.zeros(2 * n)
            vel = np.zeros(2 * n)
            vel[0::2] = m["rotor_speed"][k]
            pos[1::2] = m["servo"][k]
            w.write(bags.JOINT_STATES, bags.JOINT_STATE,
                    JointState(header=bags.header(ns, "base_link"), name=names, position=pos,
                               velocity=vel, effort=np.zeros(0)), ns)

            def pose(xy, yaw):
                return PoseStamped(header=bags.header(ns), pose=Pose(
                    position=Point(x=float(xy[0]), y=float(xy[1]), z=0.0), orientation=_quaternion(st, float(yaw))))

            def twist(v, om):
                return TwistStamped(header=bags.header(ns), twist=Twist(
                    linear=Vector3(x=float(v[0]), y=float(v[1]), z=0.0), angular=Vector3(x=0.0, y=0.0, z=float(om))))

            w.write(bags.PLATFORM_POSE, bags.POSE, pose(m["p_c"][k], m["yaw"][k]), ns)
            w.write(bags.PLATFORM_TWIST, bags.TWIST, twist(m["v_c"][k], m["omega"][k]), ns)
            for i, t in enumerate(turrets):
                w.write(bags.turret_pose(t), bags.POSE, pose(m["p_i"][k, i], m["yaw"][k]), ns)
                w.write(bags.turret_twist(t), bags.TWIST, twist(m["v_i"][k, i], m["omega"][k]), ns)
    return bag_path
