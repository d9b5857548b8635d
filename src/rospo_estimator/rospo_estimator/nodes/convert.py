"""ROS messages <-> the core's dataclasses, field for field, stamps as integer nanoseconds."""
from builtin_interfaces.msg import Time
from geometry_msgs.msg import TwistStamped, WrenchStamped
from sensor_msgs.msg import JointState

from rospo_msgs.msg import Exchange, LoadEstimate

from rospo_estimator.io.bags import estimate_from_msg
from rospo_estimator.core.messages import Estimate, ExchangeMessage, Measurement
from rospo_estimator.nodes import wire

NS = 1_000_000_000


def to_ns(stamp) -> int:
    return stamp.sec * NS + stamp.nanosec


def to_time(ns: int) -> Time:
    return Time(sec=ns // NS, nanosec=ns % NS)


def stamp_header(header, ns: int, frame: str = "world"):
    """Set a std_msgs/Header in place: the stamp of the sample, the world frame."""
    header.stamp = to_time(ns)
    header.frame_id = frame
    return header


def joint_names(turrets) -> list[str]:
    """turret_<i>_rotor, turret_<i>_servo for each turret, in turn: the JointState layout rospo writes."""
    from rospo_estimator.io.bridge_core import rotor_joint, servo_joint
    return [name for t in turrets for name in (rotor_joint(t), servo_joint(t))]


def joint_state(stamp: int, names: list[str], joints) -> JointState:
    """A JointState on joint_names' layout: each rotor's velocity (rad/s) and servo's position
    (rad, platform frame), from [(rotor, servo)] per turret; the other fields 0."""
    msg = JointState()
    stamp_header(msg.header, stamp, "platform")
    msg.name = names
    msg.position = [v for _, servo in joints for v in (0.0, servo)]
    msg.velocity = [v for rotor, _ in joints for v in (rotor, 0.0)]
    return msg


def exchange_from_ros(msg: Exchange) -> ExchangeMessage:
    return ExchangeMessage(agent_id=msg.agent_id, sample=msg.sample, stamp_ns=to_ns(msg.header.stamp),
                           degree=msg.degree, velocity=(float(msg.velocity[0]), float(msg.velocity[1])),
                           centroid=(float(msg.centroid[0]), float(msg.centroid[1])), omega=msg.omega,
                           edge_ids=tuple(int(i) for i in msg.edge_ids),
                           edge_z=tuple(float(v) for v in msg.edge_z), flow=tuple(float(v) for v in msg.flow),
                           team_age=int(msg.team_age), converged_age=int(msg.converged_age),
                           departed_ids=tuple(int(i) for i in msg.departed_ids),
                           departed_z=tuple(float(v) for v in msg.departed_z),
                           com=(float(msg.com[0]), float(msg.com[1])), com_std=msg.com_std, com_age=int(msg.com_age),
                           com_source=int(msg.com_source), com_session=int(msg.com_session),
                           edge_lag=tuple(int(v) for v in msg.edge_lag), team_angle=msg.team_angle,
                           kept_ids=tuple(int(i) for i in msg.kept_ids), leader=int(msg.leader),
                           team_size=int(msg.team_size), tree_parent=int(msg.tree_parent),
                           tree_depth=int(msg.tree_depth), tree_up_count=int(msg.tree_up_count),
                           tree=tuple(float(v) for v in msg.tree), tree_through=int(msg.tree_through))


def estimate_from_ros(m: LoadEstimate) -> Estimate:
    return estimate_from_msg(m)


# -- raw CDR, through nodes/wire.py: what the nodes take and publish every sample ----------------
# Each reader falls back to rclpy for bytes wire.py does not read (big-endian, another layout).

def _fallback(raw, kind):
    from rclpy.serialization import deserialize_message
    return deserialize_message(raw, kind)


def twist_from_raw(raw) -> tuple[int, float, float]:
    """A TwistStamped's stamp and linear x, y."""
    v = wire.TWIST_STAMPED.decode(raw)
    if v is None:
        msg = _fallback(raw, TwistStamped)
        return to_ns(msg.header.stamp), msg.twist.linear.x, msg.twist.linear.y
    return v[0], v[2][0], v[2][1]


def wrench_from_raw(raw) -> tuple[int, float, float, float]:
    """A WrenchStamped's stamp, force x, y and torque z."""
    v = wire.WRENCH_STAMPED.decode(raw)
    if v is None:
        msg = _fallback(raw, WrenchStamped)
        w = msg.wrench
        return to_ns(msg.header.stamp), w.force.x, w.force.y, w.torque.z
    return v[0], v[2][0], v[2][1], v[3][2]


def pose_from_raw(raw) -> tuple[int, tuple[float, float, float, float]]:
    """A PoseStamped's stamp and orientation quaternion (x, y, z, w)."""
    v = wire.POSE_STAMPED.decode(raw)
    if v is None:
        from geometry_msgs.msg import PoseStamped
        msg = _fallback(raw, PoseStamped)
        q = msg.pose.orientation
        return to_ns(msg.header.stamp), (q.x, q.y, q.z, q.w)
    return v[0], v[3]


def joint_state_from_raw(raw) -> tuple[int, tuple, tuple, tuple]:
    """A JointState's stamp, names, positions and velocities."""
    v = wire.JOINT_STATE.decode(raw)
    if v is None:
        msg = _fallback(raw, JointState)
        return to_ns(msg.header.stamp), tuple(msg.name), tuple(msg.position), tuple(msg.velocity)
    return v[0], v[2], v[3], v[4]


def twist_bytes(stamp: int, vx: float, vy: float) -> bytes:
    return wire.TWIST_STAMPED.encode((stamp, "world", (vx, vy, 0.0), (0.0, 0.0, 0.0)))


def wrench_bytes(stamp: int, fx: float, fy: float, tz: float = 0.0) -> bytes:
    return wire.WRENCH_STAMPED.encode((stamp, "world", (fx, fy, 0.0), (0.0, 0.0, tz)))


def input_bytes(stamp: int, velocity, force, torque: float = 0.0) -> bytes:
    """A rospo_msgs/AgentInput: one robot's sample, velocity and force together."""
    return wire.AGENT_INPUT.encode((stamp, "world", (velocity[0], velocity[1], 0.0), (force[0], force[1], 0.0), torque))


def input_from_raw(raw) -> Measurement:
    v = wire.AGENT_INPUT.decode(raw)
    if v is None:
        from rospo_msgs.msg import AgentInput
        msg = _fallback(raw, AgentInput)
        return Measurement(to_ns(msg.header.stamp), (msg.velocity.x, msg.velocity.y), (msg.force.x, msg.force.y),
                           msg.torque)
    return Measurement(v[0], v[2][:2], v[3][:2], v[4])


def exchange_bytes(m: ExchangeMessage) -> bytes:
    return wire.EXCHANGE.encode((m.stamp_ns, "world", m.agent_id, m.sample, m.degree, m.velocity, m.centroid, m.omega,
                                 m.edge_ids, m.edge_z, m.flow, m.team_age, m.converged_age, m.departed_ids,
                                 m.departed_z, m.com, m.com_std, m.com_age, m.com_source, m.com_session, m.edge_lag,
                                 m.team_angle, m.kept_ids, m.leader, m.team_size, m.tree_parent, m.tree_depth,
                                 m.tree_up_count, m.tree, m.tree_through))


def exchange_from_raw(raw) -> ExchangeMessage:
    v = wire.EXCHANGE.decode(raw)
    if v is None:
        return exchange_from_ros(_fallback(raw, Exchange))
    (stamp, _, agent_id, sample, degree, velocity, centroid, omega, edge_ids, edge_z, flow, team_age, converged_age,
     departed_ids, departed_z, com, com_std, com_age, com_source, com_session, edge_lag, team_angle, kept_ids, leader,
     team_size, tree_parent, tree_depth, tree_up_count, tree, tree_through) = v
    return ExchangeMessage(agent_id=agent_id, sample=sample, stamp_ns=stamp, degree=degree, velocity=velocity,
                           centroid=centroid, omega=omega, edge_ids=edge_ids, edge_z=edge_z, flow=flow,
                           team_age=team_age, converged_age=converged_age, departed_ids=departed_ids,
                           departed_z=departed_z, com=com, com_std=com_std, com_age=com_age, com_source=com_source,
                           com_session=com_session, edge_lag=edge_lag, team_angle=team_angle, kept_ids=kept_ids,
                           leader=leader, team_size=team_size, tree_parent=tree_parent, tree_depth=tree_depth,
                           tree_up_count=tree_up_count, tree=tree, tree_through=tree_through)


def estimate_bytes(e: Estimate) -> bytes:
    return wire.LOAD_ESTIMATE.encode((
        e.stamp_ns, "world", e.agent_id, e.mass, e.inertia, (e.z_i[0], e.z_i[1], 0.0), (e.z_c[0], e.z_c[1], 0.0),
        e.omega, (e.v_c[0], e.v_c[1], 0.0), e.sample, e.stages_ready, e.rejected_samples, e.rejected_messages,
        e.mass_std, e.inertia_std, e.z_c_std, e.converged, e.identified, e.friction, e.rotational_friction,
        e.z_norm2_sum, e.team_converged_age, e.missed_samples, e.lost_messages, e.late_messages, e.stale_neighbors,
        e.z_i_std, e.team_size))


def estimate_from_raw(raw) -> Estimate:
    v = wire.LOAD_ESTIMATE.decode(raw)
    if v is None:
        return estimate_from_ros(_fallback(raw, LoadEstimate))
    (stamp, _, agent_id, mass, inertia, z_i, z_c, omega, v_c, sample, stages_ready, rejected_samples,
     rejected_messages, mass_std, inertia_std, z_c_std, converged, identified, friction, rotational_friction,
     z_norm2_sum, team_converged_age, missed_samples, lost_messages, late_messages, stale_neighbors, z_i_std,
     team_size) = v
    return Estimate(agent_id=agent_id, sample=sample, stamp_ns=stamp, mass=mass, inertia=inertia, z_i=z_i[:2],
                    z_c=z_c[:2], omega=omega, v_c=v_c[:2], stages_ready=stages_ready, rejected_samples=rejected_samples,
                    rejected_messages=rejected_messages, mass_std=mass_std, inertia_std=inertia_std, z_c_std=z_c_std,
                    converged=converged, identified=identified, friction=friction,
                    rotational_friction=rotational_friction, z_norm2_sum=z_norm2_sum,
                    team_converged_age=team_converged_age, missed_samples=missed_samples, lost_messages=lost_messages,
                    late_messages=late_messages, stale_neighbors=stale_neighbors, z_i_std=z_i_std,
                    team_size=team_size)


def estimate_head_from_raw(raw) -> tuple[int, int, int]:
    """A LoadEstimate's stamp, agent_id and sample, without reading the rest."""
    v = wire.LOAD_ESTIMATE_HEAD.decode(raw)
    if v is None:
        e = estimate_from_raw(raw)
        return e.stamp_ns, e.agent_id, e.sample
    return v[0], v[2], v[-1]
