"""The closed loop over the ROS graph: scripts/rospo closed-loop, and the bridge's way back to a
MAVLink vehicle."""
import json
import math
import re
import socket
import time

import numpy as np

from experiments import rospo
from fake_vehicle import ResponsiveVehicle
from processes import Process, python

LAST_LINE = re.compile(r"^tracking: v_C rms (\S+) m/s, omega rms (\S+) rad/s; "
                       r"known-parameter controller: (\S+) m/s, (\S+) rad/s$")


def test_closed_loop_command_runs_the_graph_like_the_in_process_loop(tmp_path):
    """Simulator, bridge and four agents as processes, lockstep: the robots identify the load,
    switch together, track; the run equals the in-process closed loop, and the last line is
    the one interfaces.md section 6 gives."""
    from rospo_estimator import closed_loop as cl
    from rospo_estimator.sim.scenario import SCENARIOS
    out = tmp_path / "run"
    done = rospo("closed-loop", "--scenario", "rospo_ideal", "--duration", "70", "--out", out, timeout=400)
    assert done.returncode == 0, done.stdout + done.stderr
    last = done.stdout.strip().splitlines()[-1]
    match = LAST_LINE.match(last)
    assert match, last
    v, w, v0, w0 = (float(x) for x in match.groups())
    assert v < 0.03 and w < 0.05 and v0 < 0.03 and w0 < 0.05
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["tracking"]["v_c_rms"] == float(f"{metrics['tracking']['v_c_rms']}")
    switched = set(metrics["switched_at_s"].values())
    assert len(switched) == 1 and None not in switched
    for name in ("tracking.png", "estimates.png", "truth.npz", "platform.yaml", "graph.yaml"):
        assert (out / name).exists(), name
    from rospo_estimator.io.bags import bag_topics
    topics = bag_topics(out / "bag")
    assert {"/rospo/joint_commands", "/agent_3/force_command", "/agent_1/estimate", "/rospo/reference"} <= set(topics)
    truth = np.load(out / "truth.npz")
    rec = cl.closed_loop_run(SCENARIOS["rospo_ideal"].with_(duration=70.0))
    assert truth["v_c"].shape == np.asarray(rec.v_c).shape
    assert np.abs(truth["v_c"] - np.asarray(rec.v_c)).max() < 1e-9          # the same loop, message for message
    assert np.abs(truth["omega"] - np.asarray(rec.omega)).max() < 1e-9


def test_a_robot_that_joins_the_live_graph_while_the_team_excites_switches_with_it(tmp_path):
    """Live: agents 1-3 start as a team of three (graph and num_agents without 4); agent 4
    starts 10 s in (-p wait_for_team:=true), announces itself, and its neighbour takes it in.
    The team counts four, identifies the load again, and all four switch to the law together
    and track (measured 0.7 mm/s and 0.7 mrad/s; the in-process loop 0.7 and 0.6)."""
    out = tmp_path / "run"
    done = rospo("closed-loop", "--scenario", "rospo_ideal", "--duration", "90", "--live", "--join", "4@10",
                 "--no-plots", "--out", out, timeout=400)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "started agent_4 at t = 10 s" in done.stdout
    metrics = json.loads((out / "metrics.json").read_text())
    switched = [metrics["switched_at_s"][str(a)] for a in (1, 2, 3, 4)]
    assert None not in switched and min(switched) > 10.0 and max(switched) - min(switched) < 0.5, switched
    assert metrics["tracking"]["v_c_rms"] < 0.005 and metrics["tracking"]["omega_rms"] < 0.01, metrics["tracking"]
    assert "agent 4 joins as a neighbour" in (out / "logs" / "agent_3.log").read_text()


def test_closed_loop_refuses_a_kill_in_lockstep_and_an_unknown_scenario(tmp_path):
    done = rospo("closed-loop", "--kill", "2@10", "--out", tmp_path / "a", timeout=60)
    assert done.returncode != 0 and "--kill needs --live" in done.stderr + done.stdout
    done = rospo("closed-loop", "--join", "4@10", "--out", tmp_path / "c", timeout=60)
    assert done.returncode != 0 and "--join needs --live" in done.stderr + done.stdout
    done = rospo("closed-loop", "--scenario", "nowhere", "--out", tmp_path / "b", timeout=60)
    assert done.returncode != 0 and "unknown scenario 'nowhere'" in done.stderr + done.stdout


COMMANDER = r'''
import math, sys, time, rclpy
from geometry_msgs.msg import WrenchStamped
from sensor_msgs.msg import JointState
from rospo_estimator.nodes import qos
rclpy.init()
node = rclpy.create_node("commander")
got = []
node.create_subscription(JointState, "/rospo/joint_commands", lambda m: got.append(m), qos.input_qos("live"))
pubs = [node.create_publisher(WrenchStamped, f"/agent_{a}/force_command", qos.publisher_qos("live")) for a in range(1, 5)]
end = time.monotonic() + 30
while time.monotonic() < end and not all(node.count_subscribers(p.topic_name) for p in pubs):
    rclpy.spin_once(node, timeout_sec=0.1)
time.sleep(1.0)
for k in range(20):
    stamp = time.time_ns()
    for a, p in enumerate(pubs):
        m = WrenchStamped()
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp, 10**9)
        angle = 0.7 * a + 0.3 * k
        m.wrench.force.x, m.wrench.force.y = (0.5 + 0.1 * a) * math.cos(angle), (0.5 + 0.1 * a) * math.sin(angle)
        p.publish(m)
    end = time.monotonic() + 0.2
    while time.monotonic() < end:
        rclpy.spin_once(node, timeout_sec=0.02)
for m in got:
    print("J", " ".join(repr(v) for v in m.velocity), "|", " ".join(repr(v) for v in m.position))
'''


def test_joint_commands_reach_a_mavlink_vehicle_as_the_same_rotor_speeds_and_servo_angles(tmp_path):
    """Force commands in; the bridge publishes /rospo/joint_commands and sends RC_CHANNELS_OVERRIDE
    to a fake vehicle over UDP, which then runs the rotors and servos it was told: the two paths
    agree within the PWM quantization (1 us: rotor_speed_max / 1000, and pi/500 rad)."""
    from pathlib import Path

    from rospo_bringup.launcher import NodeSpec, executable_path
    from rospo_estimator.io.files import load_platform
    config = Path(__file__).resolve().parents[1] / "src/rospo_bringup/config/rospo_platform.yaml"
    platform = load_platform(config)
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    spec = NodeSpec("bridge", "rospo_estimator", "bridge", {"platform_file": str(config), "mode": "live",
                                                            "source": "mavlink",
                                                            "mavlink_url": f"udpin:127.0.0.1:{port}"})
    bridge = Process([str(executable_path(spec)), *spec.ros_args()], "bridge")
    vehicle = ResponsiveVehicle(("127.0.0.1", port), platform.mavlink, platform.rotor_speed_max)
    commander = python(COMMANDER, "commander")
    try:
        assert commander.wait(timeout=90) == 0, commander.output() + bridge.output()
        time.sleep(0.5)
    finally:
        vehicle.close()
        bridge.stop()
    rows = [line[2:].split("|") for line in commander.output().splitlines() if line.startswith("J ")]
    assert len(rows) >= 15, commander.output() + bridge.output()
    assert len(vehicle.told) >= 15
    told = {tuple(np.round(r, 6)) + tuple(np.round(s, 6)) for r, s, _ in vehicle.told}
    rotor_step = platform.rotor_speed_max / (platform.mavlink.motor_pwm_max - platform.mavlink.motor_pwm_min)
    servo_step = platform.mavlink.servo_rad_per_us[0]
    matched = 0
    for velocity, position in rows:
        v = [float(x) for x in velocity.split()]
        p = [float(x) for x in position.split()]
        rotor, servo = v[0::2], p[1::2]
        assert all(r > 0 for r in rotor)
        best = min(vehicle.told, key=lambda c: max(abs(a - b) for a, b in zip(c[0] + c[1], rotor + servo)))
        assert max(abs(a - b) for a, b in zip(best[0], rotor)) <= 0.5 * rotor_step + 1e-9
        assert max(abs(math.remainder(a - b, 2 * math.pi)) for a, b in zip(best[1], servo)) <= 0.5 * servo_step + 1e-9
        matched += 1
    assert matched == len(rows) and told
    # channels rospo does not drive are left alone
    assert all(pwm[0] != 65535 and pwm[4] != 65535 and pwm[10] == 65535 for _, _, pwm in vehicle.told)
