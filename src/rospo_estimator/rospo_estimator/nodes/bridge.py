"""The hardware bridge on the ROS graph: experiment topics (or MAVLink) to every agent's inputs.

    ros2 run rospo_estimator bridge --ros-args -p platform_file:=platform.yaml

Subscribes /rospo/joint_states, /rospo/mocap/platform/pose and /rospo/mocap/turret_<i>/twist;
publishes /agent_<i>/force (WrenchStamped, world) and /agent_<i>/contact_twist (TwistStamped,
world) for agent i driving turret i, all on the stamps of turret_1's twist (see bridge_core);
the same samples as one rospo_msgs/AgentInput each on /agent_<i>/input, which rospo's agents
take instead (the pair is published only while something subscribes to it).
With source:=mavlink, rotor speeds, servo angles and yaw come from a MAVLink 2 link instead.
With source:=replay, the same topics come batched on /rospo/replay (rospo_msgs/RecordedBatch),
as `scripts/rospo play` sends a bag: one delivery per sample instead of one per topic.

The way back (interfaces.md section 6): /agent_<i>/force_command (WrenchStamped, world) of
every robot becomes /rospo/joint_commands (JointState: turret_<i>_rotor velocity, rad/s, and
turret_<i>_servo position, rad, platform frame), through the platform yaw at the command's
stamp and within the platform file's rotor_speed_max and servo_range; /rospo/command_error
carries the net force the limits took away (applied - asked, N). With source:=mavlink the same
commands also go to the vehicle as RC_CHANNELS_OVERRIDE (io/mavlink.py).
"""

from geometry_msgs.msg import PoseStamped, TwistStamped, WrenchStamped
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from rospo_msgs.msg import AgentInput, RecordedBatch

from rospo_estimator.io import bags
from rospo_estimator.nodes import qos
from rospo_estimator.io.bridge_core import Actuators, BridgeCore, CommandCore, yaw_from_quaternion
from rospo_estimator.io.files import ConfigError, load_platform
from rospo_estimator.nodes.util import required, run
from rospo_estimator.nodes.wire import batch_parts
from rospo_estimator.nodes.convert import (input_bytes, joint_names, joint_state, joint_state_from_raw, pose_from_raw,
                                           stamp_header, twist_bytes, twist_from_raw, wrench_bytes, wrench_from_raw)


SOURCES = ("topics", "mavlink", "replay")


class BridgeNode(Node):
    def __init__(self):
        super().__init__("rospo_bridge")
        path = required(self, "platform_file", Parameter.Type.STRING)
        self.mode = self.declare_parameter("mode", "live").value
        source = self.declare_parameter("source", "topics").value
        url = self.declare_parameter("mavlink_url", "udpin:127.0.0.1:14550").value
        if self.mode not in qos.MODES:
            raise SystemExit(f"bridge: mode must be one of {qos.MODES}, got {self.mode!r}")
        if source not in SOURCES:
            raise SystemExit(f"bridge: source must be one of {SOURCES}, got {source!r}")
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
        # Every sample also as one AgentInput per robot, and the split pair above only while
        # something subscribes to it: rospo's agents take the one and leave the pair, and one
        # delivery per robot and sample instead of two is what keeps the graph up at 500 Hz.
        self._input_pubs = [self.create_publisher(AgentInput, f"/agent_{i}/input", out_qos) for i in range(1, n + 1)]
        self._split = [(True, True)] * n
        self.create_timer(0.2, self._watch_split)
        # Raw CDR in and out (nodes/wire.py): rosidl's Python messages cost more than the work.
        self.mavlink = None
        self._handlers = {bags.turret_twist(turret): (lambda raw, i=i: self.core.turret_twist(i, *twist_from_raw(raw)))
                          for i, turret in enumerate(p.turrets)}
        self._handlers[bags.JOINT_STATES] = lambda raw: self.core.joint_state(*joint_state_from_raw(raw))
        self._handlers[bags.PLATFORM_POSE] = self._take_pose
        self.batches_taken = self.batches_rejected = 0
        if source == "replay":
            self.create_subscription(RecordedBatch, bags.REPLAY, self._on_batch, in_qos, raw=True)
        else:
            for turret in p.turrets:
                self._subscribe(TwistStamped, bags.turret_twist(turret), in_qos)
        if source == "topics":
            self._subscribe(JointState, bags.JOINT_STATES, in_qos)
            self.create_subscription(PoseStamped, bags.PLATFORM_POSE, self._on_pose, in_qos, raw=True)
        elif source == "mavlink":
            from rospo_estimator.io.mavlink import MavlinkSource
            try:
                self.mavlink = MavlinkSource(url, p)
            except (ConfigError, OSError, ValueError) as exc:
                raise SystemExit(f"bridge: {exc}") from None
            self.create_timer(0.002, self._poll_mavlink)
        self.commands = CommandCore(Actuators(p.thrust_coefficient, p.servo_offsets, p.rotor_speed_max, p.servo_range),
                                    n, self.mode == "lockstep")
        self._joint_names = joint_names(p.turrets)
        self._joint_pub = self.create_publisher(JointState, bags.JOINT_COMMANDS, out_qos)
        self._error_pub = self.create_publisher(WrenchStamped, bags.COMMAND_ERROR, out_qos)
        self._both = _BothWays(self.core, self.commands)
        for i in range(n):
            self.create_subscription(WrenchStamped, f"/agent_{i + 1}/force_command",
                                     lambda raw, i=i: self._on_command(i, raw), in_qos, raw=True)
        self.published = 0
        self.get_logger().info(f"bridge: {n} turrets of '{p.name}', source {source}, mode {self.mode}")

    def _subscribe(self, kind, topic: str, qos_profile) -> None:
        self.create_subscription(kind, topic, lambda raw: self._on_topic(topic, raw), qos_profile, raw=True)

    def _on_topic(self, topic: str, raw: bytes) -> None:
        self._handlers[topic](raw)
        self._flush()

    def _on_pose(self, raw: bytes) -> None:
        self._take_pose(raw)
        self._flush()
        self._flush_commands()

    def _take_pose(self, raw: bytes) -> None:
        stamp, q = pose_from_raw(raw)
        self._both.platform_yaw(stamp, yaw_from_quaternion(*q))

    def _on_batch(self, raw: bytes) -> None:
        """A RecordedBatch: each message as if it had come on its own topic, then one flush."""
        parts = batch_parts(raw)
        if parts is None:
            self.batches_rejected += 1
            self.get_logger().warning(f"bridge: a {bags.REPLAY} message that is not a RecordedBatch "
                                      f"({self.batches_rejected} so far), dropped", throttle_duration_sec=1.0)
            return
        self.batches_taken += 1
        for topic, part in parts:
            handler = self._handlers.get(topic)
            if handler is not None:
                handler(part)
        self._flush()
        self._flush_commands()

    def _on_command(self, index: int, raw: bytes) -> None:
        stamp, fx, fy, _ = wrench_from_raw(raw)
        self.commands.force_command(index, stamp, fx, fy)
        self._flush_commands()

    def _flush_commands(self) -> None:
        for stamp, joints, error in self.commands.resolve():
            self._joint_pub.publish(joint_state(stamp, self._joint_names, joints))
            err = WrenchStamped()
            stamp_header(err.header, stamp)
            err.wrench.force.x, err.wrench.force.y = error
            self._error_pub.publish(err)
            if self.mavlink is not None:
                self.mavlink.send_commands(joints)

    def _poll_mavlink(self) -> None:
        if self.mavlink.poll(self._both):
            self._flush()
            self._flush_commands()

    def _flush(self) -> None:
        for stamp, rows in self.core.resolve():
            for i, (velocity, force) in enumerate(rows):
                self._input_pubs[i].publish(input_bytes(stamp, velocity, force))
                want_force, want_twist = self._split[i]
                if want_force:
                    self._force_pubs[i].publish(wrench_bytes(stamp, *force))
                if want_twist:
                    self._twist_pubs[i].publish(twist_bytes(stamp, *velocity))
            self.published += 1

    def _watch_split(self) -> None:
        split = [(f.get_subscription_count() > 0, t.get_subscription_count() > 0)
                 for f, t in zip(self._force_pubs, self._twist_pubs)]
        if split != self._split:
            wanted = [f"/agent_{i + 1}/{name}" for i, pair in enumerate(split)
                      for name, on in zip(("force", "contact_twist"), pair) if on]
            self.get_logger().info("bridge: the split pair published on " + (", ".join(wanted) or "no topic")
                                   + " (subscribed to); /agent_<i>/input on every one")
        self._split = split

    def close(self) -> None:
        a = self.commands.actuators
        back = (f", {self.commands.sent} joint commands ({a.saturated} of {a.commands} turret commands limited, "
                f"{self.commands.rejected} non-finite rejected)" if self.commands.sent or self.commands.rejected else "")
        batches = (f" from {self.batches_taken} batches on {bags.REPLAY}" + (f" ({self.batches_rejected} refused)"
                   if self.batches_rejected else "")) if self.batches_taken or self.batches_rejected else ""
        self.get_logger().info(f"bridge: {self.published} samples published{batches}{back}")
        if self.mavlink is not None:
            self.mavlink.close()


class _BothWays:
    """The bridge core as its inputs see it, with the yaw going to the way back as well: the
    forward path forgets yaw values once their samples are out, the commands come later."""

    def __init__(self, core: BridgeCore, commands: CommandCore):
        self._core, self._commands = core, commands

    def platform_yaw(self, stamp: int, yaw: float) -> None:
        self._core.platform_yaw(stamp, yaw)
        self._commands.platform_yaw(stamp, yaw)

    def __getattr__(self, name):
        return getattr(self._core, name)


def main(argv=None) -> None:
    run(BridgeNode, argv)


if __name__ == "__main__":
    main()
