"""ros2 launch rospo_bringup agent.launch.py agent_id:=2 neighbors:=[1,3] num_agents:=4

One robot's estimator, for running each robot on its own computer (mode live).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node
from launch_ros.parameter_descriptions import ParameterValue


def generate_launch_description():
    names = ("agent_id", "neighbors", "num_agents", "mode", "sample_time")
    defaults = {"mode": "live", "sample_time": "0.0"}
    args = [DeclareLaunchArgument(n, default_value=defaults[n]) if n in defaults else DeclareLaunchArgument(n)
            for n in names]
    params = {"agent_id": ParameterValue(LaunchConfiguration("agent_id"), value_type=int),
              "neighbors": ParameterValue(LaunchConfiguration("neighbors"), value_type=list[int]),
              "num_agents": ParameterValue(LaunchConfiguration("num_agents"), value_type=int),
              "mode": LaunchConfiguration("mode"),
              "sample_time": ParameterValue(LaunchConfiguration("sample_time"), value_type=float)}
    return LaunchDescription(args + [Node(package="rospo_estimator", executable="agent",
                                          name=["agent_", LaunchConfiguration("agent_id")],
                                          parameters=[params], output="screen")])
