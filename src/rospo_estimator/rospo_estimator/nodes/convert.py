"""ROS messages <-> the core's dataclasses, field for field, stamps as integer nanoseconds."""
from builtin_interfaces.msg import Time
from geometry_msgs.msg import TwistStamped, WrenchStamped
from sensor_msgs.msg import JointState

from rospo_msgs.msg import Exchange, LoadEstimate

from rospo_estimator.io.bags import estimate_from_msg
from rospo_estimator.core.messages import Estimate, ExchangeMessage, Measurement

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


def measurement(twist: TwistStamped, wrench: WrenchStamped) -> Measurement:
    return Measurement(to_ns(twist.header.stamp), (twist.twist.linear.x, twist.twist.linear.y),
                       (wrench.wrench.force.x, wrench.wrench.force.y), wrench.wrench.torque.z)


def exchange_to_ros(m: ExchangeMessage) -> Exchange:
    msg = Exchange()
    stamp_header(msg.header, m.stamp_ns)
    msg.agent_id = m.agent_id
    msg.sample = m.sample
    msg.degree = m.degree
    msg.velocity = list(m.velocity)
    msg.centroid = list(m.centroid)
    msg.omega = m.omega
    msg.edge_ids = list(m.edge_ids)
    msg.edge_z = list(m.edge_z)
    msg.flow = list(m.flow)
    msg.team_age = m.team_age
    msg.converged_age = m.converged_age
    msg.departed_ids = list(m.departed_ids)
    msg.departed_z = list(m.departed_z)
    msg.com = list(m.com)
    msg.com_std = m.com_std
    msg.com_age = m.com_age
    msg.com_source = m.com_source
    msg.com_session = m.com_session
    msg.edge_lag = list(m.edge_lag)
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
                           edge_lag=tuple(int(v) for v in msg.edge_lag))


def estimate_to_ros(e: Estimate) -> LoadEstimate:
    msg = LoadEstimate()
    stamp_header(msg.header, e.stamp_ns)
    msg.agent_id = e.agent_id
    msg.mass = e.mass
    msg.inertia = e.inertia
    msg.z_i.x, msg.z_i.y = e.z_i
    msg.z_c.x, msg.z_c.y = e.z_c
    msg.omega = e.omega
    msg.v_c.x, msg.v_c.y = e.v_c
    msg.sample = e.sample
    msg.stages_ready = e.stages_ready
    msg.rejected_samples = e.rejected_samples
    msg.rejected_messages = e.rejected_messages
    msg.mass_std = e.mass_std
    msg.inertia_std = e.inertia_std
    msg.z_c_std = e.z_c_std
    msg.converged = e.converged
    msg.identified = e.identified
    msg.friction = list(e.friction)
    msg.rotational_friction = list(e.rotational_friction)
    msg.z_norm2_sum = e.z_norm2_sum
    msg.team_converged_age = e.team_converged_age
    msg.missed_samples = e.missed_samples
    msg.lost_messages = e.lost_messages
    msg.late_messages = e.late_messages
    msg.stale_neighbors = e.stale_neighbors
    msg.z_i_std = e.z_i_std
    return msg


def estimate_from_ros(m: LoadEstimate) -> Estimate:
    return estimate_from_msg(m)
