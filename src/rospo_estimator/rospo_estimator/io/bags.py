"""Experiment bags (interfaces.md section 1) and estimate bags, read and written with rosbags (MCAP)."""
from collections.abc import Iterator
from pathlib import Path

import numpy as np
from rosbags.rosbag2 import Reader, Writer
from rosbags.rosbag2.writer import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

JOINT_STATES = "/rospo/joint_states"
PLATFORM_POSE = "/rospo/mocap/platform/pose"
PLATFORM_TWIST = "/rospo/mocap/platform/twist"
# The closed loop (interfaces.md section 6), and the simulator's truth for recording.
REFERENCE = "/rospo/reference"
JOINT_COMMANDS = "/rospo/joint_commands"
COMMAND_ERROR = "/rospo/command_error"
SIM_COM_TWIST = "/rospo/sim/com_twist"
REPLAY = "/rospo/replay"            # a bag's messages batched, player to bridge (rospo_msgs/RecordedBatch)
POSE = "geometry_msgs/msg/PoseStamped"
TWIST = "geometry_msgs/msg/TwistStamped"
JOINT_STATE = "sensor_msgs/msg/JointState"
WRENCH = "geometry_msgs/msg/WrenchStamped"
LOAD_ESTIMATE = "rospo_msgs/msg/LoadEstimate"


def turret_pose(turret: str) -> str:
    return f"/rospo/mocap/{turret}/pose"


def turret_twist(turret: str) -> str:
    return f"/rospo/mocap/{turret}/twist"


def _msg_dir() -> Path:
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory("rospo_msgs")) / "msg"
    except Exception:            # outside a ROS environment: the source tree
        return Path(__file__).resolve().parents[3] / "rospo_msgs" / "msg"


_TYPESTORE = None


def typestore():
    """Jazzy's types plus rospo_msgs, parsed from the package's own .msg files."""
    global _TYPESTORE
    if _TYPESTORE is None:
        store = get_typestore(Stores.ROS2_JAZZY)
        types = {}
        for msg in sorted(_msg_dir().glob("*.msg")):
            types.update(get_types_from_msg(msg.read_text(), f"rospo_msgs/msg/{msg.stem}"))
        store.register(types)
        _TYPESTORE = store
    return _TYPESTORE


def stamp_ns(header) -> int:
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def header(ns: int, frame: str = "world"):
    store = typestore()
    Time = store.types["builtin_interfaces/msg/Time"]
    Header = store.types["std_msgs/msg/Header"]
    return Header(stamp=Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000), frame_id=frame)


class BagWriter:
    """An MCAP rosbag2 directory; connections are made on first use of a topic."""

    def __init__(self, path, compress: bool = False):
        self.store = typestore()
        self._writer = Writer(Path(path), version=9, storage_plugin=StoragePlugin.MCAP)
        if compress:   # zstd chunks inside the MCAP file: still plain MCAP storage for rosbag2
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._connections = {}

    def __enter__(self):
        self._writer.open()
        return self

    def __exit__(self, *exc):
        self._writer.close()

    def write(self, topic: str, msgtype: str, message, time_ns: int) -> None:
        conn = self._connections.get(topic)
        if conn is None:
            conn = self._writer.add_connection(topic, msgtype, typestore=self.store)
            self._connections[topic] = conn
        self._writer.write(conn, time_ns, bytes(self.store.serialize_cdr(message, msgtype)))

    def write_raw(self, topic: str, msgtype: str, raw: bytes, time_ns: int) -> None:
        """A message already in CDR (as rclpy receives it with raw=True)."""
        conn = self._connections.get(topic)
        if conn is None:
            conn = self._writer.add_connection(topic, msgtype, typestore=self.store)
            self._connections[topic] = conn
        self._writer.write(conn, time_ns, raw)


def read_messages(path, topics=None) -> Iterator[tuple[str, int, object]]:
    """(topic, bag time ns, message) in bag order."""
    store = typestore()
    with Reader(Path(path)) as reader:
        conns = [c for c in reader.connections if topics is None or c.topic in topics]
        for conn, t, raw in reader.messages(connections=conns):
            yield conn.topic, t, store.deserialize_cdr(raw, conn.msgtype)


def message_counts(path) -> dict[str, int]:
    """Messages per topic, from the bag's metadata."""
    with Reader(Path(path)) as reader:
        counts: dict[str, int] = {}
        for c in reader.connections:
            counts[c.topic] = counts.get(c.topic, 0) + c.msgcount
        return counts


def bag_topics(path) -> dict[str, str]:
    with Reader(Path(path)) as reader:
        return {c.topic: c.msgtype for c in reader.connections}


def estimate_from_msg(m):
    """A core Estimate from a LoadEstimate, whether rosbags' or rclpy's (same field names)."""
    from rospo_estimator.core.messages import Estimate
    return Estimate(agent_id=m.agent_id, sample=m.sample, stamp_ns=stamp_ns(m.header), mass=m.mass,
                    inertia=m.inertia, z_i=(m.z_i.x, m.z_i.y), z_c=(m.z_c.x, m.z_c.y), omega=m.omega,
                    v_c=(m.v_c.x, m.v_c.y), stages_ready=m.stages_ready, rejected_samples=m.rejected_samples,
                    rejected_messages=m.rejected_messages, mass_std=m.mass_std, inertia_std=m.inertia_std,
                    z_c_std=m.z_c_std, converged=m.converged, identified=m.identified,
                    friction=(float(m.friction[0]), float(m.friction[1])),
                    rotational_friction=(float(m.rotational_friction[0]), float(m.rotational_friction[1])),
                    z_norm2_sum=float(getattr(m, "z_norm2_sum", float("nan"))),
                    team_converged_age=int(getattr(m, "team_converged_age", 0)),
                    missed_samples=int(getattr(m, "missed_samples", 0)),
                    lost_messages=int(getattr(m, "lost_messages", 0)),
                    late_messages=int(getattr(m, "late_messages", 0)),
                    stale_neighbors=int(getattr(m, "stale_neighbors", 0)),
                    z_i_std=float(getattr(m, "z_i_std", float("nan"))),
                    team_size=int(getattr(m, "team_size", 0)))


def estimate_message(estimate):
    """A rospo_msgs/msg/LoadEstimate for a core Estimate."""
    store = typestore()
    Vector3 = store.types["geometry_msgs/msg/Vector3"]
    Msg = store.types[LOAD_ESTIMATE]

    def vec(v):
        return Vector3(x=float(v[0]), y=float(v[1]), z=0.0)

    return Msg(header=header(estimate.stamp_ns), agent_id=estimate.agent_id, mass=float(estimate.mass),
               inertia=float(estimate.inertia), z_i=vec(estimate.z_i), z_c=vec(estimate.z_c),
               omega=float(estimate.omega), v_c=vec(estimate.v_c), sample=estimate.sample,
               stages_ready=estimate.stages_ready, rejected_samples=estimate.rejected_samples,
               rejected_messages=estimate.rejected_messages, mass_std=float(estimate.mass_std),
               inertia_std=float(estimate.inertia_std), z_c_std=float(estimate.z_c_std),
               converged=estimate.converged, identified=estimate.identified,
               friction=np.array(estimate.friction, dtype=np.float64),
               rotational_friction=np.array(estimate.rotational_friction, dtype=np.float64),
               z_norm2_sum=float(estimate.z_norm2_sum), team_converged_age=int(estimate.team_converged_age),
               missed_samples=int(estimate.missed_samples), lost_messages=int(estimate.lost_messages),
               late_messages=int(estimate.late_messages), stale_neighbors=int(estimate.stale_neighbors),
               z_i_std=float(estimate.z_i_std), team_size=int(estimate.team_size))

