"""ROS 2 params files read as rcl reads them, alike in `offline`, in `play` and in the nodes."""
import json
import subprocess
import sys
from types import SimpleNamespace

import pytest
import yaml

from rospo_estimator.io.params import node_parameters, params_file_overrides

# A node that prints what rclpy gave it of x, y and z.
NODE = r'''
import json, sys, rclpy
from rclpy.node import Node
rclpy.init(args=sys.argv)
node = Node("agent_3")
print(json.dumps({k: node.declare_parameter(k, 0.0).value for k in "xyz"}))
node.destroy_node()
rclpy.shutdown()
'''

FILES = {
    "own section first": {"agent_3": {"ros__parameters": {"x": 3.0}},
                          "/**": {"ros__parameters": {"x": 1.0, "y": 1.0}}},
    "own section last": {"/**": {"ros__parameters": {"x": 1.0, "y": 1.0}},
                         "/agent_3": {"ros__parameters": {"y": 3.0, "z": 3.0}}},
    "wildcards and a namespace": {"/*": {"ros__parameters": {"x": 2.0}},
                                  "/**/agent_3": {"ros__parameters": {"y": 2.0}},
                                  "/*/agent_3": {"ros__parameters": {"z": 9.0}},
                                  "/other": {"ros__parameters": {"z": 8.0}}},
    "nested names": {"/": {"agent_3": {"ros__parameters": {"x": 4.0}}},
                     "/ns": {"agent_3": {"ros__parameters": {"y": 8.0}}}},
}


def rclpy_reads(path) -> dict:
    run = subprocess.run([sys.executable, "-c", NODE, "--ros-args", "--params-file", str(path)],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr[-2000:]
    return json.loads(run.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("name", sorted(FILES))
def test_a_node_reads_a_params_file_as_rclpy_does(name, tmp_path):
    """The order of the sections decides, not how specific they are: what rclpy 7.1.6 does."""
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(FILES[name], sort_keys=False))
    ours = {"x": 0.0, "y": 0.0, "z": 0.0, **node_parameters(path, "/agent_3")}
    assert ours == rclpy_reads(path)


def test_a_params_file_rcl_refuses_is_refused(tmp_path):
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump({"/agent_*": {"ros__parameters": {"x": 1.0}}}))
    run = subprocess.run([sys.executable, "-c", NODE, "--ros-args", "--params-file", str(path)],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode != 0
    with pytest.raises(ValueError, match="node name '/agent_\\*'"):
        node_parameters(path, "/agent_3")
    path.write_text("- not\n- a mapping\n")
    with pytest.raises(ValueError, match="maps node names"):
        node_parameters(path, "/agent_3")


def test_one_robot_of_the_team_gets_its_own_parameters(tmp_path):
    """offline builds each robot's parameters from the sections its node would read, and the
    command line wins over every section (as it does in `play`, which writes each node its file)."""
    from rospo_estimator.cli.common import agent_params, estimator_params
    path = tmp_path / "estimator.yaml"
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"thrust_tolerance": 0.01, "mass_memory": 40.0,
                                                                "sample_time": 9.0}},
                                    "agent_2": {"ros__parameters": {"thrust_tolerance": 0.03, "mass_memory": 30.0}}},
                                   sort_keys=False))
    args = SimpleNamespace(params=str(path), param=["mass_memory=50"])
    team = estimator_params(args, 3, 0.01)
    assert (team.thrust_tolerance, team.mass_memory, team.sample_time) == (0.01, 50.0, 0.01)
    own = agent_params(args, (1, 2, 3), 0.01)
    assert own == {2: team.replace(thrust_tolerance=0.03)}
    assert params_file_overrides(path) == {"thrust_tolerance": 0.01, "mass_memory": 40.0}
    path.write_text(yaml.safe_dump({"/*": {"ros__parameters": {"mass_memory": 20.0}}}))
    assert params_file_overrides(path) == {"mass_memory": 20.0} == params_file_overrides(path, "/agent_1")


def test_play_gives_each_node_the_file_the_command_line_and_the_graph_in_that_order(tmp_path):
    """What the nodes of `play` read, from the files resolve_parameters writes them, read by rclpy."""
    from rospo_bringup.launcher import NodeSpec, node_specs, resolve_parameters
    from rospo_estimator.core.graph import Graph
    path = tmp_path / "estimator.yaml"
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"x": 1.0, "y": 1.0, "sample_time": 5.0}},
                                    "agent_3": {"ros__parameters": {"y": 3.0, "z": 3.0}}}, sort_keys=False))
    graph = Graph.build((1, 2, 3), [(1, 2), (2, 3)])
    specs = node_specs(graph, "p.yaml", "live", 0.01) + [NodeSpec("link", "rospo_estimator", "link", {"delay": 0.1})]
    resolve_parameters(specs, path, {"z": 7.0}, tmp_path / "params")
    agent3 = next(s for s in specs if s.name == "agent_3")
    assert agent3.parameters == {} and agent3.ros_args()[-2:] == ["--params-file", str(tmp_path / "params/agent_3.yaml")]
    read = yaml.safe_load((tmp_path / "params/agent_3.yaml").read_text())["/**"]["ros__parameters"]
    assert read == {"x": 1.0, "y": 3.0, "sample_time": 0.01, "z": 7.0, "agent_id": 3, "neighbors": [2],
                    "num_agents": 3, "mode": "live"}
    assert rclpy_reads(tmp_path / "params/agent_3.yaml") == {"x": 1.0, "y": 3.0, "z": 7.0}
    assert next(s for s in specs if s.name == "link").parameters == {"delay": 0.1}     # not an agent's


def test_a_misspelt_name_in_one_agents_section_is_said(tmp_path, capsys):
    """rclpy ignores an override that the node does not declare: in a section for one robot
    that is a typo that would change nothing, silently. Wildcard sections are for every node
    (the bridge's names too) and say nothing."""
    from rospo_estimator.cli.common import agent_params
    path = tmp_path / "estimator.yaml"
    path.write_text(yaml.safe_dump({"/**": {"ros__parameters": {"platform_file": "p.yaml"}},
                                    "agent_2": {"ros__parameters": {"thrust_tolerence": 0.03, "control": True,
                                                                    "gain_rate": 3.0}}}))
    agent_params(SimpleNamespace(params=str(path), param=[]), (1, 2, 3), 0.01)
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"rospo: warning: {path}: /agent_2 sets 'thrust_tolerence', which the agent node does not "
                   "declare (ignored)"]


AGENT_NODE = r'''
import json, sys, rclpy
rclpy.init(args=["agent", "--ros-args", "-p", "agent_id:=2", "-p", "neighbors:=[1,3]", "-p", "num_agents:=4",
                 "-p", "control:=true"])
from rospo_estimator.nodes.agent import AgentNode
node = AgentNode()
print(json.dumps(sorted(node.get_parameters_by_prefix(""))))
'''


def test_the_agent_nodes_parameters_are_the_ones_the_check_knows():
    from rospo_estimator.io.params import agent_node_parameters
    run = subprocess.run([sys.executable, "-c", AGENT_NODE], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0, run.stderr[-2000:]
    declared = set(json.loads(run.stdout.strip().splitlines()[-1]))
    assert declared == set(agent_node_parameters())
