"""Experiments on disk: a bag of section 1, its platform and graph files, and (simulated) truth.

Reading resamples every stream onto the stamps of the first turret's twist, each robot taking
the newest value of every other stream at or before that stamp, as the bridge does live.
"""
import bisect
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import bags
from .bridge_core import rotor_joint, servo_joint, turret_force, yaw_from_quaternion
from .core.graph import Graph
from .core.messages import Measurement
from .files import Platform, graph_yaml, platform_yaml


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


class _Stream:
    def __init__(self):
        self.stamps: list[int] = []
        self.values: list = []

    def add(self, stamp: int, value) -> None:
        if self.stamps and stamp <= self.stamps[-1]:      # late or repeated: keep time order
            i = bisect.bisect_left(self.stamps, stamp)
            if i < len(self.stamps) and self.stamps[i] == stamp:
                return
            self.stamps.insert(i, stamp)
            self.values.insert(i, value)
            return
        self.stamps.append(stamp)
        self.values.append(value)

    def at(self, stamp: int):
        i = bisect.bisect_right(self.stamps, stamp) - 1
        return self.values[i] if i >= 0 else None


def read_experiment(path, platform: Platform, graph: Graph) -> Experiment:
    check_bag(path, platform)
    if len(graph.agents) != len(platform.turrets) or sorted(graph.agents) != list(range(1, len(platform.turrets) + 1)):
        raise ExperimentError(f"graph agents {list(graph.agents)} do not match the platform's "
                              f"{len(platform.turrets)} turrets (agent k drives turret k)")
    streams = {t: _Stream() for t in required_topics(platform)}
    joints = {j: _Stream() for t in platform.turrets for j in (rotor_joint(t), servo_joint(t))}
    for topic, _, msg in bags.read_messages(path, set(streams)):
        ns = bags.stamp_ns(msg.header)
        if topic == bags.JOINT_STATES:
            for i, name in enumerate(msg.name):
                if name in joints:
                    value = msg.velocity[i] if name.endswith("_rotor") else msg.position[i]
                    joints[name].add(ns, float(value))
        elif topic.endswith("/pose"):
            p, q = msg.pose.position, msg.pose.orientation
            streams[topic].add(ns, (p.x, p.y, yaw_from_quaternion(q.x, q.y, q.z, q.w)))
        else:
            lin, ang = msg.twist.linear, msg.twist.angular
            streams[topic].add(ns, (lin.x, lin.y, ang.z))
    grid = streams[bags.turret_twist(platform.turrets[0])].stamps
    samples, yaws, positions, twists, turret_pos = [], [], [], [], []
    for stamp in grid:
        pose = streams[bags.PLATFORM_POSE].at(stamp)
        yaw = pose[2] if pose else math.nan
        sample = {}
        for a, (turret, offset) in enumerate(zip(platform.turrets, platform.servo_offsets), start=1):
            twist = streams[bags.turret_twist(turret)].at(stamp)
            rotor = joints[rotor_joint(turret)].at(stamp)
            servo = joints[servo_joint(turret)].at(stamp)
            if twist is None or rotor is None or servo is None or pose is None:
                velocity, force = (math.nan, math.nan), (math.nan, math.nan)
            else:
                velocity = (twist[0], twist[1])
                force = turret_force(platform.thrust_coefficient, rotor, servo, offset, yaw)
            sample[a] = Measurement(stamp, velocity, force, 0.0)
        samples.append(sample)
        yaws.append(yaw)
        positions.append(pose[:2] if pose else (math.nan, math.nan))
        twists.append(streams[bags.PLATFORM_TWIST].at(stamp) or (math.nan,) * 3)
        turret_pos.append([(streams[bags.turret_pose(t)].at(stamp) or (math.nan,) * 3)[:2] for t in platform.turrets])
    return Experiment(samples, np.array(grid, dtype=np.int64), np.array(yaws), np.array(positions),
                      np.array(twists), np.array(turret_pos))


# -- writing a simulated experiment -----------------------------------------------------------

EPOCH_NS = 1_700_000_000 * 1_000_000_000    # stamps start here, like a real clock


def _quaternion(store, yaw: float):
    Q = store.types["geometry_msgs/msg/Quaternion"]
    return Q(x=0.0, y=0.0, z=math.sin(0.5 * yaw), w=math.cos(0.5 * yaw))


def write_experiment(traj, out_dir, compress: bool = True) -> Path:
    """out_dir/{bag/, platform.yaml, graph.yaml, truth.npz}; returns the bag path."""
    from .sim.platform import Trajectory   # noqa: F401  (documentation of the argument's type)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    sc = traj.scenario
    n = sc.num_turrets
    turrets = [f"turret_{i}" for i in range(1, n + 1)]
    platform = Platform(sc.name, sc.thrust_coefficient, tuple(turrets), (0.0,) * n, sc.mass, sc.inertia)
    (out / "platform.yaml").write_text(platform_yaml(platform))
    (out / "graph.yaml").write_text(graph_yaml(Graph.build(range(1, n + 1), sc.edges)))
    m = traj.measured
    stamps = traj.stamps_ns + EPOCH_NS
    np.savez_compressed(out / "truth.npz", stamps_ns=stamps, t=traj.t, p_c=traj.p_c, yaw=traj.yaw,
                        v_c=traj.v_c, omega=traj.omega, p_i=traj.p_i, v_i=traj.v_i, f_i=traj.f_i,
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
