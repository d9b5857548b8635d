"""The ground everything stands on: messages over real DDS between processes, and bags both ways."""
import math

from processes import python

PUBLISHER = r'''
import math, rclpy, time
from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy
from rospo_msgs.msg import LoadEstimate
rclpy.init()
node = rclpy.create_node("smoke_pub")
qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
pub = node.create_publisher(LoadEstimate, "/agent_7/estimate", qos)
msg = LoadEstimate()
msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id = 1700000000, 123456789, "world"
msg.agent_id, msg.mass, msg.inertia, msg.omega = 7, 5.35, 0.6156, -0.25
msg.z_i.x, msg.z_i.y, msg.z_c.x, msg.z_c.y, msg.v_c.x, msg.v_c.y = 0.1, -0.2, 0.003, math.nan, 0.5, 1e-9
for _ in range(200):
    pub.publish(msg)
    rclpy.spin_once(node, timeout_sec=0.05)
'''

SUBSCRIBER = r'''
import rclpy, sys
from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy
from rospo_msgs.msg import LoadEstimate
rclpy.init()
node = rclpy.create_node("smoke_sub")
got = []
qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL)
node.create_subscription(LoadEstimate, "/agent_7/estimate", got.append, qos)
while not got:
    rclpy.spin_once(node, timeout_sec=0.1)
m = got[0]
print("GOT", repr((m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id, m.agent_id, m.mass, m.inertia,
       m.omega, m.z_i.x, m.z_i.y, m.z_c.x, m.z_c.y, m.v_c.x, m.v_c.y)), flush=True)
'''


def test_two_processes_exchange_load_estimates_over_dds():
    sub = python(SUBSCRIBER, "smoke-sub")
    pub = python(PUBLISHER, "smoke-pub")
    try:
        assert sub.wait(timeout=60) == 0, sub.output()
    finally:
        pub.stop()
        sub.stop()
    line = next(line for line in sub.output().splitlines() if line.startswith("GOT "))
    values = eval(line[4:], {"nan": math.nan})
    expected = (1700000000, 123456789, "world", 7, 5.35, 0.6156, -0.25, 0.1, -0.2, 0.003, math.nan, 0.5, 1e-9)
    assert len(values) == len(expected)
    for got, want in zip(values, expected):
        assert (math.isnan(got) and math.isnan(want)) if isinstance(want, float) and math.isnan(want) else got == want


def _estimate(agent, k):
    from rospo_estimator.core.messages import Estimate
    return Estimate(agent_id=agent, sample=k, stamp_ns=1_700_000_000_000_000_000 + k * 10_000_000,
                    mass=5.0 + k / 7, inertia=math.nan if k == 0 else 0.6 + k / 1000,
                    z_i=(0.1 * agent, -0.3), z_c=(1e-300, -2.5e-7), omega=-k / 3, v_c=(math.pi, -math.e),
                    stages_ready=0b11111111111, rejected_samples=k, rejected_messages=2 * k)


def test_rosbags_bag_of_load_estimates_reads_back_in_rclpy(tmp_path):
    from rclpy.serialization import deserialize_message
    from rosbags.rosbag2 import Reader

    from rospo_estimator.cli.report import read_estimates, write_estimates
    from rospo_msgs.msg import LoadEstimate

    written = {a: [_estimate(a, k) for k in range(20)] for a in (1, 2)}
    write_estimates(tmp_path / "bag", written)
    assert list((tmp_path / "bag").glob("*.mcap"))
    seen = 0
    with Reader(tmp_path / "bag") as reader:
        assert {c.topic for c in reader.connections} == {"/agent_1/estimate", "/agent_2/estimate"}
        for conn, _, raw in reader.messages():
            m = deserialize_message(bytes(raw), LoadEstimate)
            e = written[m.agent_id][m.sample]
            assert (m.header.stamp.sec * 10**9 + m.header.stamp.nanosec) == e.stamp_ns
            assert m.mass == e.mass and m.omega == e.omega and m.v_c.x == e.v_c[0] and m.v_c.y == e.v_c[1]
            assert (m.z_c.x, m.z_c.y, m.z_i.x, m.z_i.y) == (*e.z_c, *e.z_i)
            assert math.isnan(m.inertia) if math.isnan(e.inertia) else m.inertia == e.inertia
            assert (m.rejected_samples, m.rejected_messages, m.stages_ready) == (e.rejected_samples, e.rejected_messages, e.stages_ready)
            seen += 1
    assert seen == 40
    back = read_estimates(tmp_path / "bag")
    assert [e.mass for e in back[2]] == [e.mass for e in written[2]]


def test_rclpy_serialized_exchange_reads_in_rosbags():
    from rclpy.serialization import serialize_message

    from rospo_estimator.io import bags
    from rospo_msgs.msg import Exchange

    msg = Exchange(agent_id=3, sample=99, degree=2, omega=math.nan, edge_ids=[2, 4],
                   edge_z=[0.1, -0.2, math.nan, math.nan], flow=[float(i) / 3 for i in range(27)])
    msg.velocity = [0.25, -1.5]
    msg.centroid = [1e-3, 2e-3]
    raw = serialize_message(msg)
    back = bags.typestore().deserialize_cdr(raw, "rospo_msgs/msg/Exchange")
    assert back.agent_id == 3 and back.sample == 99 and list(back.edge_ids) == [2, 4]
    assert list(back.flow) == [float(i) / 3 for i in range(27)]
    assert back.edge_z[1] == -0.2 and math.isnan(back.edge_z[2]) and math.isnan(back.omega)
    # and with the spanning tree's fields (totals "tree"), none of them empty
    msg.tree_parent, msg.tree_depth, msg.tree_up_count, msg.tree_through = 2, 1, 1, -5
    msg.tree = [-1e7, 1.5, -2.0, 0.25, 3.0, -3e7, 2.5, -1.0, 0.5, 4.0]
    back = bags.typestore().deserialize_cdr(serialize_message(msg), "rospo_msgs/msg/Exchange")
    assert (back.tree_parent, back.tree_depth, back.tree_up_count, back.tree_through) == (2, 1, 1, -5)
    assert list(back.tree) == msg.tree.tolist()


def test_launch_files_and_bringup_configs_are_well_formed():
    import py_compile
    from pathlib import Path

    import yaml

    from rospo_bringup.launcher import node_specs
    from rospo_estimator.core.params import EstimatorParams
    from rospo_estimator.io.files import load_graph, load_platform
    from rospo_estimator.io.params import params_file_overrides

    bringup = Path(__file__).resolve().parents[1] / "src/rospo_bringup"
    for launch in (bringup / "launch").glob("*.launch.py"):
        py_compile.compile(str(launch), doraise=True)
    graph = load_graph(bringup / "config/rospo_graph.yaml")
    platform = load_platform(bringup / "config/rospo_platform.yaml")
    assert platform.mavlink is not None and len(platform.turrets) == len(graph.agents) == 4
    overrides = params_file_overrides(bringup / "config/estimator.yaml")
    assert EstimatorParams(num_agents=4, **overrides) == EstimatorParams(num_agents=4)  # the defaults, exactly
    assert "/**" in yaml.safe_load((bringup / "config/estimator.yaml").read_text())
    specs = node_specs(graph, "p.yaml", "live", 0.01, "e.yaml")
    agent2 = next(s for s in specs if s.name == "agent_2")
    assert agent2.ros_args() == ["--ros-args", "-r", "__node:=agent_2", "-p", "agent_id:=2", "-p", "neighbors:=[1,3]",
                                 "-p", "num_agents:=4", "-p", "mode:=live", "-p", "sample_time:=0.01",
                                 "--params-file", "e.yaml"]


def test_topics_and_echo_see_a_live_publisher():
    from experiments import rospo
    pub = python(PUBLISHER.replace("range(200)", "range(100000)"), "topics-pub")
    try:
        listing = rospo("topics", "--window", "1.0", timeout=60)
        echo = rospo("echo", "/agent_7/estimate", "--count", "1", timeout=60)
    finally:
        pub.stop()
    assert listing.returncode == 0, listing.stderr
    line = next(line for line in listing.stdout.splitlines() if line.startswith("/agent_7/estimate"))
    assert "rospo_msgs/msg/LoadEstimate" in line and " Hz" in line and "pubs 1" in line
    rate = float(line.split("LoadEstimate")[1].split("Hz")[0])
    assert rate > 5.0
    assert echo.returncode == 0, echo.stderr
    assert "agent_id: 7" in echo.stdout and "mass: 5.35" in echo.stdout and "z_c.y: nan" in echo.stdout


def test_launch_plans_start_what_the_launch_files_promise(tmp_path):
    """What rospo.launch.py and agent.launch.py would start (their plans; ros2 launch itself is
    not installed here): every argument described, node names and process labels alike."""
    from pathlib import Path

    import pytest

    from rospo_bringup import launch_plan
    bringup = Path(__file__).resolve().parents[1] / "src/rospo_bringup"
    for arguments in (launch_plan.ROSPO_ARGUMENTS, launch_plan.AGENT_ARGUMENTS, launch_plan.CLOSED_LOOP_ARGUMENTS):
        for name, _, text in arguments:
            assert text and "interfaces.md" not in text, name
    specs = launch_plan.rospo_nodes(str(bringup / "config/rospo_graph.yaml"), str(bringup / "config/rospo_platform.yaml"))
    assert [s.name for s in specs] == ["bridge", "agent_1", "agent_2", "agent_3", "agent_4"]
    assert specs[2].parameters == {"agent_id": 2, "neighbors": [1, 3], "num_agents": 4, "mode": "live",
                                   "sample_time": 0.01}
    assert "source" not in specs[0].parameters          # the bridge's own default: topics
    replay = launch_plan.rospo_nodes(str(bringup / "config/rospo_graph.yaml"),
                                     str(bringup / "config/rospo_platform.yaml"), source="replay")
    assert replay[0].parameters["source"] == "replay" and replay[1:] == specs[1:]
    with pytest.raises(launch_plan.LaunchArgumentError, match="source must be topics or replay"):
        launch_plan.rospo_nodes(str(bringup / "config/rospo_graph.yaml"), str(bringup / "config/rospo_platform.yaml"),
                                source="mavlink")
    (agent,) = launch_plan.agent_nodes("2", "[1,3]", "4")
    assert agent.name == "agent_2" and agent.parameters["neighbors"] == [1, 3] and agent.parameters["sample_time"] == 0.0
    with pytest.raises(launch_plan.LaunchArgumentError, match="neighbors"):
        launch_plan.agent_nodes("2", "1,3,", "4")
    bad = tmp_path / "graph.yaml"
    bad.write_text("graph: {agents: [1, 2, 3], edges: [[1, 2]]}\n")
    with pytest.raises(ValueError, match="not connected"):
        launch_plan.rospo_nodes(str(bad), str(bringup / "config/rospo_platform.yaml"))
    loop = launch_plan.closed_loop_nodes("rospo_ideal", duration="30", out_dir=str(tmp_path / "loop"))
    assert [s.name for s in loop] == ["platform_sim", "bridge", "agent_1", "agent_2", "agent_3", "agent_4"]
    assert loop[0].parameters["truth_file"] == str(tmp_path / "loop" / "truth.npz")
    assert all(s.parameters["control"] is True for s in loop[2:]) and "control" not in loop[1].parameters
    assert (tmp_path / "loop" / "platform.yaml").exists() and loop[1].parameters["platform_file"].endswith("platform.yaml")
    with pytest.raises(launch_plan.LaunchArgumentError, match="unknown scenario"):
        launch_plan.closed_loop_nodes("nowhere", out_dir=str(tmp_path / "x"))
    for launch in ("rospo.launch.py", "agent.launch.py", "closed_loop.launch.py"):   # thin: plan and arguments only
        text = (bringup / "launch" / launch).read_text()
        assert "launch_actions import description" in text and "Node(" not in text


def test_nodes_publish_synchronously_unless_the_user_chose(monkeypatch):
    """Fast DDS's asynchronous publishing cost the 200 Hz graph a tenth of the machine
    (nodes/util.py): rospo's processes default to synchronous, and keep a user's own choice."""
    from rospo_estimator.nodes.util import middleware_defaults
    monkeypatch.delenv("RMW_FASTRTPS_PUBLICATION_MODE", raising=False)
    middleware_defaults()
    import os
    assert os.environ["RMW_FASTRTPS_PUBLICATION_MODE"] == "SYNCHRONOUS"
    monkeypatch.setenv("RMW_FASTRTPS_PUBLICATION_MODE", "ASYNCHRONOUS")
    middleware_defaults()
    assert os.environ["RMW_FASTRTPS_PUBLICATION_MODE"] == "ASYNCHRONOUS"
