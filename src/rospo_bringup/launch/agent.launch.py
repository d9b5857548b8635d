"""ros2 launch rospo_bringup agent.launch.py agent_id:=2 neighbors:=[1,3] num_agents:=4

One robot's estimator, for running each robot on its own computer (mode live): the node of
rospo_bringup.launch_plan.agent_nodes, which the tests check.
"""
from rospo_bringup.launch_actions import description
from rospo_bringup.launch_plan import AGENT_ARGUMENTS, agent_nodes


def generate_launch_description():
    return description(AGENT_ARGUMENTS, agent_nodes)
