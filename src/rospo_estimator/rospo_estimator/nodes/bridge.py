"""The hardware bridge on the ROS graph: experiment topics (or MAVLink) to every agent's inputs.

    ros2 run rospo_estimator bridge --ros-args -p platform_file:=platform.yaml

Subscribes /rospo/joint_states, /rospo/mocap/platform/pose and /rospo/mocap/turret_<i>/twist;
publishes /agent_<i>/force (WrenchStamped, world) and /agent_<i>/contact_twist (TwistStamped,
world) for agent i driving turret i, all on the stamps of turret_1's twist (see bridge_core).
With source:=mavlink, rotor speeds, servo angles and yaw come from a MAVLink 2 link instead.
"""
from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from rospo_estimator.io import bags
from rospo_estimator.nodes import qos
from rospo_estimator.io.bridge_core import BridgeCore
from rospo_estimator.io.files import ConfigError, load_platform
from rospo_estimator.nodes.util import required, run
from rospo_estimator.nodes.convert import stamp_header, to_ns


class BridgeNode(Node):
    def __init__(self):
        super().__init__("rospo_bridge")
        path = required(self, "platform_file", Parameter.Type.STRING)
        self.mode = self.declare_parameter("mode", "live").value
        source = self.declare_parameter("source", "topics").value
        url = self.declare_parameter("mavlink_url", "udpin:127.0.0.1:14550").value
        if self.mode not in qos.MODES:
            raise SystemExit(f"bridge: mode must be one of {qos.MODES}, got {self.mode!r}")
        if source not in ("topics", "mavlink"):
            raise SystemExit(f"bridge: source must be 'topics' or 'mavlink', got {source!r}")
        try:
            self.platform = load_platform(path)
        except ConfigError as exc:
            raise SystemExit(f"bridge: {exc}") from None
        p = self.platform
        self.core = BridgeCore(p.thrust_coefficient, p.turrets, p.servo_offsets, self.mode == "lockstep")
        in_qos, out_qos = qos.input_qos(self.mode), qos.publisher_qos(self.mode)
        n = len(p.turrets)
        self._force_pubs = [self.create_publisher(WrenchStamped, f"/agent_{i}/force", out_qos) for i in range(1, n + 1)]
        self._twist_pubs = [self.create_publisher(TwistStamped, f"/agent_{i}/contact_twist", out_qos)
                            for i in range(1, n + 1)]
        for i, turret in enumerate(p.turrets):
            self.create_subscription(TwistStamped, bags.turret_twist(turret),
                                     lambda msg, i=i: self._on_twist(i, msg), in_qos)
        self.mavlink = None
        if source == "topics":
            self.create_subscription(JointState, bags.JOINT_STATES, self._on_joints, in_qos)
            self.create_subscription(PoseStamped, bags.PLATFORM_POSE, self._on_pose, in_qos)
        else:
            from rospo_estimator.io.mavlink import MavlinkSource
            try:
                self.mavlink = MavlinkSource(url, p)
            except (ConfigError, OSError, ValueError) as exc:
                raise SystemExit(f"bridge: {exc}") from None
            self.create_timer(0.002, self._poll_mavlink)
        self.published = 0
        self.get_logger().info(f"bridge: {n} turrets of '{p.name}', source {source}, mode {self.mode}")

    def _on_joints(self, msg: JointState) -> None:
        self.core.joint_state(to_ns(msg.header.stamp), msg.name, msg.position, msg.velocity)
        self._flush()

    def _on_pose(self, msg: PoseStamped) -> None:
        q = msg.pose.orientation
        self.core.platform_pose(to_ns(msg.header.stamp), q.x, q.y, q.z, q.w)
        self._flush()

    def _on_twist(self, index: int, msg: TwistStamped) -> None:
        self.core.turret_twist(index, to_ns(msg.header.stamp), msg.twist.linear.x, msg.twist.linear.y)
        self._flush()

    def _poll_mavlink(self) -> None:
        if self.mavlink.poll(self.core):
            self._flush()

    def _flush(self) -> None:
        for stamp, rows in self.core.resolve():
            for i, (velocity, force) in enumerate(rows):
                twist = TwistStamped()
                stamp_header(twist.header, stamp)
                twist.twist.linear.x, twist.twist.linear.y = velocity
                wrench = WrenchStamped()
                stamp_header(wrench.header, stamp)
                wrench.wrench.force.x, wrench.wrench.force.y = force
                self._force_pubs[i].publish(wrench)
                self._twist_pubs[i].publish(twist)
            self.published += 1

    def close(self) -> None:
        self.get_logger().info(f"bridge: {self.published} samples published")
        if self.mavlink is not None:
            self.mavlink.close()


def main(argv=None) -> None:
    run(BridgeNode, argv)


if __name__ == "__main__":
    main()
