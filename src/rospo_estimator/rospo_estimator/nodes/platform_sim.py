"""A simulated platform on the ROS graph: /rospo/joint_commands in, section 1's topics out.

    ros2 run rospo_estimator platform_sim --ros-args -p scenario:=rospo_noisy -p mode:=lockstep

It plays a scenario of the simulator (sim/plant.py: its load, friction, thrust mismatch and
sensor noise) driven by the rotor speeds and servo angles it is told, as a real platform would
be. mode lockstep: sample k+1 goes out once the joint commands for sample k are in
(deterministic, as fast as the graph goes); live: one sample every 1/rate_hz s of wall time,
each pushed by the newest commands. With reference:=profile it also publishes the closed-loop
run's reference on /rospo/reference, on the samples' stamps; /rospo/sim/com_twist carries the
true CoM velocity and rate for recording. It waits for the bridge and every robot's
force_command publisher (but late_agent's, one that joins mid-run) before its first sample,
and writes the truth to truth_file (npz) when the run ends.
"""
import math
import time

import numpy as np
from geometry_msgs.msg import PoseStamped, TwistStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState

from rospo_estimator.closed_loop import ReferenceProfile
from rospo_estimator.io import bags
from rospo_estimator.nodes import qos
from rospo_estimator.nodes.convert import joint_names, joint_state, stamp_header, to_ns
from rospo_estimator.nodes.util import run
from rospo_estimator.sim.generator import by_name
from rospo_estimator.sim.plant import Plant


class PlatformSimNode(Node):
    def __init__(self):
        super().__init__("platform_sim")
        name = self.declare_parameter("scenario", "rospo_noisy").value
        noise = self.declare_parameter("noise", "").value
        friction = self.declare_parameter("friction", "").value
        self.mode = self.declare_parameter("mode", "lockstep").value
        duration = self.declare_parameter("duration", 0.0).value
        reference = self.declare_parameter("reference", "profile").value
        self.truth_file = self.declare_parameter("truth_file", "").value
        self.start_delay = self.declare_parameter("start_delay", 2.0).value
        # A robot that joins mid-run (closed-loop --join): not waited for; its turret idles until it commands.
        self.late_agent = self.declare_parameter("late_agent", 0).value
        if self.mode not in qos.MODES:
            raise SystemExit(f"platform_sim: mode must be one of {qos.MODES}, got {self.mode!r}")
        if reference not in ("profile", "none"):
            raise SystemExit(f"platform_sim: reference must be 'profile' or 'none', got {reference!r}")
        try:
            sc = by_name(name, noise, friction)
        except ValueError as exc:
            raise SystemExit(f"platform_sim: {exc}") from None
        self.sc = sc.with_(duration=duration) if duration > 0 else sc
        self.plant = Plant(self.sc)
        self.turrets = [f"turret_{i}" for i in range(1, self.sc.num_turrets + 1)]
        self.profile = ReferenceProfile(self.sc.duration) if reference == "profile" else None
        self.steps = int(round(self.sc.duration * self.sc.rate_hz))
        out_qos, in_qos = qos.publisher_qos(self.mode), qos.input_qos(self.mode)
        self._joints_pub = self.create_publisher(JointState, bags.JOINT_STATES, out_qos)
        self._pose_pub = self.create_publisher(PoseStamped, bags.PLATFORM_POSE, out_qos)
        self._twist_pub = self.create_publisher(TwistStamped, bags.PLATFORM_TWIST, out_qos)
        self._turret_pose = [self.create_publisher(PoseStamped, bags.turret_pose(t), out_qos) for t in self.turrets]
        self._turret_twist = [self.create_publisher(TwistStamped, bags.turret_twist(t), out_qos) for t in self.turrets]
        self._reference_pub = self.create_publisher(TwistStamped, bags.REFERENCE, out_qos)
        self._truth_pub = self.create_publisher(TwistStamped, bags.SIM_COM_TWIST, qos.estimate_qos())
        self.create_subscription(JointState, bags.JOINT_COMMANDS, self._on_commands, in_qos)
        self._names = joint_names(self.turrets)
        self._index = {name: (k // 2, k % 2 == 0) for k, name in enumerate(self._names)}   # (turret, is rotor)
        self._commands = [(0.0, 0.0)] * self.sc.num_turrets
        self._waiting: int | None = None        # lockstep: the stamp whose commands we wait for
        self._ready_since: float | None = None
        self.started = self.finished = False
        self._truth = {"t": [], "v_c": [], "omega": [], "yaw": [], "p_c": [], "reference": [], "joints": []}
        self._start_timer = self.create_timer(0.1, self._check_start)
        self._tick = None
        self.get_logger().info(f"platform_sim: scenario {self.sc.name}, {self.sc.num_turrets} turrets at "
                               f"{self.sc.rate_hz:g} Hz for {self.sc.duration:g} s, mode {self.mode}, "
                               f"reference {reference}")

    # -- start: the bridge and every robot present ------------------------------------------
    def _check_start(self) -> None:
        if self.started:
            return
        present = (self.count_subscribers(bags.turret_twist(self.turrets[0])) > 0
                   and self.count_publishers(bags.JOINT_COMMANDS) > 0
                   and all(self.count_publishers(f"/agent_{i}/force_command") > 0
                           for i in range(1, self.sc.num_turrets + 1) if i != self.late_agent))
        if not present:
            self._ready_since = None
            return
        now = time.monotonic()
        if self._ready_since is None:
            self._ready_since = now
        if now - self._ready_since < self.start_delay:
            return
        self.started = True
        self._start_timer.cancel()
        self.get_logger().info("platform_sim: bridge and robots present, starting")
        if self.mode == "live":
            self._live_start = time.monotonic()
            self._tick = self.create_timer(1.0 / self.sc.rate_hz, self._live_tick)
        else:
            self._publish_sample()

    # -- commands in, samples out -----------------------------------------------------------
    def _on_commands(self, msg: JointState) -> None:
        joints = list(self._commands)
        for n, name in enumerate(msg.name):
            entry = self._index.get(name)
            if entry is None:
                continue
            i, is_rotor = entry
            value = msg.velocity[n] if is_rotor else msg.position[n]
            if math.isfinite(value):
                joints[i] = (value, joints[i][1]) if is_rotor else (joints[i][0], value)
        self._commands = joints
        if self.mode == "lockstep" and self._waiting is not None and to_ns(msg.header.stamp) == self._waiting:
            self._waiting = None
            self._advance()

    def _live_tick(self) -> None:
        """Keep to the wall clock: a late timer (a busy machine) advances several samples, so
        that the platform runs in real time whatever the graph does."""
        due = int((time.monotonic() - self._live_start) * self.sc.rate_hz)
        while not self.finished and self.plant.k < due:
            self._advance()

    def _advance(self) -> None:
        self.plant.step(self._commands)
        self._publish_sample()

    def _publish_sample(self) -> None:
        if self.plant.k > self.steps:
            self._finish()
            return
        sample = self.plant.sense()
        truth = self.plant.truth()
        stamp = sample.stamp_ns
        if self.profile is not None:
            ref = self.profile(truth["t"])
            msg = TwistStamped()
            stamp_header(msg.header, stamp)
            msg.twist.linear.x, msg.twist.linear.y = ref.velocity
            msg.twist.angular.z = ref.omega
            self._reference_pub.publish(msg)
            self._truth["reference"].append((*ref.velocity, ref.omega))
        self._joints_pub.publish(joint_state(stamp, self._names, list(zip(sample.rotor_speed, sample.servo))))
        self._pose_pub.publish(_pose(stamp, sample.p_c, sample.yaw))
        self._twist_pub.publish(_twist(stamp, sample.v_c, sample.omega))
        for i in range(self.sc.num_turrets):
            self._turret_pose[i].publish(_pose(stamp, sample.p_i[i], sample.yaw))
            self._turret_twist[i].publish(_twist(stamp, sample.v_i[i], 0.0))
        self._truth_pub.publish(_twist(stamp, truth["v_c"], truth["omega"]))
        for key in ("t", "v_c", "omega", "yaw", "p_c"):
            self._truth[key].append(truth[key])
        self._truth["joints"].append(list(self._commands))
        if self.mode == "lockstep":
            self._waiting = stamp

    def _finish(self) -> None:
        if self.finished:
            return
        self.finished = True
        if self._tick is not None:
            self._tick.cancel()
        self.write_truth()
        self.get_logger().info(f"platform_sim: done, {self.plant.k} samples")

    def write_truth(self) -> None:
        if not self.truth_file or not self._truth["t"]:
            return
        arrays = {k: np.asarray(v, dtype=float) for k, v in self._truth.items() if v}
        np.savez(self.truth_file, mass=self.sc.mass, inertia=self.sc.inertia, rate_hz=self.sc.rate_hz, **arrays)

    def close(self) -> None:
        if not self.finished:
            self.write_truth()
        self.get_logger().info(f"platform_sim: {self.plant.k} samples simulated")


def _pose(stamp: int, xy, yaw: float) -> PoseStamped:
    msg = PoseStamped()
    stamp_header(msg.header, stamp)
    msg.pose.position.x, msg.pose.position.y = xy
    msg.pose.orientation.z, msg.pose.orientation.w = math.sin(0.5 * yaw), math.cos(0.5 * yaw)
    return msg


def _twist(stamp: int, v, omega: float) -> TwistStamped:
    msg = TwistStamped()
    stamp_header(msg.header, stamp)
    msg.twist.linear.x, msg.twist.linear.y = v
    msg.twist.angular.z = float(omega)
    return msg


def main(argv=None) -> None:
    run(PlatformSimNode, argv)


if __name__ == "__main__":
    main()
