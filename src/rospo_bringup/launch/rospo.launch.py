"""ros2 launch rospo_bringup rospo.launch.py graph_file:=G.yaml platform_file:=P.yaml [mode:=live]
                                             [params_file:=estimator.yaml] [sample_time:=0.01]
                                             [source:=topics]

The bridge and one agent per node of the graph file, for a full ROS 2 install: the same commands
scripts/rospo starts here (rospo_bringup.launch_plan.rospo_nodes, which the tests check).
"""
from rospo_bringup.launch_actions import description
from rospo_bringup.launch_plan import ROSPO_ARGUMENTS, rospo_nodes


def generate_launch_description():
    return description(ROSPO_ARGUMENTS, rospo_nodes)
