"""The bridge's MAVLink input against a fake vehicle: a .tlog it wrote, and live datagrams over UDP."""
import math
import socket
import sys
from pathlib import Path

import numpy as np

from experiments import experiment
from processes import Process
from rospo_estimator.io import bags
from rospo_estimator.io.bridge_core import BridgeCore, turret_force
from rospo_estimator.io.experiment import read_experiment
from fake_vehicle import DEFAULT_MAP, motion_from_bag, stream
from rospo_estimator.io.files import load_graph, load_platform, platform_yaml
from rospo_estimator.io.mavlink import MavlinkSource, ned_to_enu_yaw

# Quantization of the link: 1 rpm and 1 us of PWM (pi/500 rad): well under 1 % of a turret's force.
TOLERANCE = 0.01


def mavlink_platform(exp):
    p = load_platform(exp / "platform.yaml")
    return p.__class__(**{**p.__dict__, "mavlink": DEFAULT_MAP})


def relative_error(a, b):
    return np.linalg.norm(np.asarray(a) - np.asarray(b), axis=-1) / np.maximum(np.linalg.norm(np.asarray(b), axis=-1), 1e-6)


def test_ned_yaw_becomes_enu():
    assert ned_to_enu_yaw(0.0) == math.pi / 2          # facing north: +y in ENU
    assert abs(ned_to_enu_yaw(math.pi / 2)) < 1e-15     # facing east: +x in ENU
    assert ned_to_enu_yaw(-math.pi / 2) == math.pi      # facing west


def test_tlog_path_gives_the_joint_state_forces(tmp_path):
    exp = experiment("rospo_noisy", 6.0)
    platform = mavlink_platform(exp)
    grid, rotor, servo, yaw = motion_from_bag(exp / "bag", platform)
    tlog = tmp_path / "vehicle.tlog"
    stream(grid, rotor, servo, yaw, DEFAULT_MAP, tlog=str(tlog))

    core = BridgeCore(platform.thrust_coefficient, platform.turrets, platform.servo_offsets, lockstep=True)
    source = MavlinkSource(str(tlog), platform)
    while not source.done:
        source.poll(core)
    source.close()
    assert source.received == 3 * len(grid)
    for topic, _, msg in bags.read_messages(exp / "bag", {bags.turret_twist(t) for t in platform.turrets}):
        core.turret_twist(int(topic.split("_")[-1].split("/")[0]) - 1, bags.stamp_ns(msg.header),
                          msg.twist.linear.x, msg.twist.linear.y)
    resolved = core.resolve(flush=True)
    via_mavlink = np.array([[row[1] for row in rows] for _, rows in resolved])
    via_joints = np.array([[s[a].force for a in (1, 2, 3, 4)]
                           for s in read_experiment(exp / "bag", platform, load_graph(exp / "graph.yaml")).samples])
    assert via_mavlink.shape == via_joints.shape
    # the .tlog's times are microseconds: the grid stamps keep the values of their own sample
    assert relative_error(via_mavlink, via_joints).max() < TOLERANCE


def test_live_udp_datagrams_from_a_fake_vehicle_process(tmp_path):
    exp = experiment("rospo_noisy", 6.0)
    platform = mavlink_platform(exp)
    (tmp_path / "platform.yaml").write_text(platform_yaml(platform))
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    source = MavlinkSource(f"udpin:127.0.0.1:{port}", platform)

    class Recorder:
        def __init__(self):
            self.rotor, self.servo, self.yaw = [], [], []

        def rotor_speed(self, i, stamp, value):
            if i == 0:
                self.rotor.append([])
            self.rotor[-1].append(value)

        def servo_angle(self, i, stamp, value):
            if i == 0:
                self.servo.append([])
            self.servo[-1].append(value)

        def platform_yaw(self, stamp, value):
            self.yaw.append(value)

    got = Recorder()
    vehicle = Process([sys.executable, str(Path(__file__).parent / "fake_vehicle.py"), str(exp / "bag"), "--platform",
                       str(tmp_path / "platform.yaml"), "--udp", f"127.0.0.1:{port}", "--rate", "4"], "vehicle")
    try:
        while vehicle.alive() or source.poll(got):
            source.poll(got)
    finally:
        vehicle.stop()
        source.close()
    assert "sent" in vehicle.output()
    grid, rotor, servo, yaw = motion_from_bag(exp / "bag", platform)
    n = min(len(got.rotor), len(got.servo), len(got.yaw))
    assert n > 0.95 * len(grid), f"only {n} of {len(grid)} samples arrived over loopback"
    k = platform.thrust_coefficient
    for i in range(n):
        for t in range(4):
            want = turret_force(k, rotor[i][t], servo[i][t], 0.0, yaw[i])
            have = turret_force(k, got.rotor[i][t], got.servo[i][t], 0.0, got.yaw[i])
            assert relative_error(have, want) < TOLERANCE, (i, t, have, want)


BRIDGE_CHECK = r'''
import sys, time, rclpy
from geometry_msgs.msg import TwistStamped, WrenchStamped
from rospo_estimator.io import bags
from rospo_estimator.nodes import qos
bag, n = sys.argv[1], int(sys.argv[2])
rclpy.init()
node = rclpy.create_node("mavlink_bridge_check")
got = {}
for a in range(1, 5):
    node.create_subscription(WrenchStamped, f"/agent_{a}/force",
        lambda m, a=a: got.setdefault(a, []).append((m.header.stamp.sec * 10**9 + m.header.stamp.nanosec,
                                                      m.wrench.force.x, m.wrench.force.y)), qos.publisher_qos("lockstep"))
pubs = {a: node.create_publisher(TwistStamped, f"/rospo/mocap/turret_{a}/twist", qos.publisher_qos("lockstep"))
        for a in range(1, 5)}
end = time.monotonic() + 30
while time.monotonic() < end and not all(node.count_subscribers(p.topic_name) for p in pubs.values()):
    rclpy.spin_once(node, timeout_sec=0.1)
for _ in range(10):
    rclpy.spin_once(node, timeout_sec=0.05)
from rosbags.rosbag2 import Reader
with Reader(bag) as reader:
    conns = [c for c in reader.connections if c.topic.endswith("/twist") and "turret" in c.topic]
    for conn, _, raw in reader.messages(connections=conns):
        pubs[int(conn.topic.split("_")[-1].split("/")[0])].publish(bytes(raw))
        rclpy.spin_once(node, timeout_sec=0.0)
end = time.monotonic() + 30
while time.monotonic() < end and sum(len(v) for v in got.values()) < 4 * n:
    rclpy.spin_once(node, timeout_sec=0.05)
for a in sorted(got):
    for stamp, fx, fy in got[a]:
        print(a, stamp, repr(fx), repr(fy))
'''


def test_bridge_node_in_mavlink_mode_publishes_the_joint_state_forces(tmp_path):
    from rospo_bringup.launcher import NodeSpec, executable_path
    from rospo_estimator.io.files import platform_yaml
    exp = experiment("rospo_noisy", 6.0)
    platform = mavlink_platform(exp)
    (tmp_path / "platform.yaml").write_text(platform_yaml(platform))
    grid, rotor, servo, yaw = motion_from_bag(exp / "bag", platform)
    stream(grid, rotor, servo, yaw, DEFAULT_MAP, tlog=str(tmp_path / "vehicle.tlog"))
    spec = NodeSpec("bridge", "rospo_estimator", "bridge", {
        "platform_file": str(tmp_path / "platform.yaml"), "mode": "lockstep", "source": "mavlink",
        "mavlink_url": str(tmp_path / "vehicle.tlog")})
    bridge = Process([str(executable_path(spec)), *spec.ros_args()], "bridge")
    check = Process([sys.executable, "-c", BRIDGE_CHECK, str(exp / "bag"), str(len(grid))], "check")
    try:
        assert check.wait(timeout=90) == 0, check.output()
    finally:
        check.stop()
        bridge.stop()
    rows = [line.split() for line in check.output().splitlines() if line[:1].isdigit()]
    forces = {}
    for a, stamp, fx, fy in rows:
        forces[(int(a), int(stamp))] = (float(fx), float(fy))
    via_joints = read_experiment(exp / "bag", platform, load_graph(exp / "graph.yaml"))
    compared = 0
    for sample in via_joints.samples:
        for a in (1, 2, 3, 4):
            m = sample[a]
            assert (a, m.stamp_ns) in forces, f"bridge published no force for agent {a} at {m.stamp_ns}"
            assert relative_error(forces[(a, m.stamp_ns)], m.force) < TOLERANCE
            compared += 1
    assert compared == 4 * len(grid)
