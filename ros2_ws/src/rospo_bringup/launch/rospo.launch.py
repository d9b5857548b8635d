"""ros2 launch rospo_bringup rospo.launch.py graph_file:=G.yaml platform_file:=P.yaml [mode:=live]
                                             [params_file:=estimator.yaml] [sample_time:=0.01]

The bridge and one agent per node of the graph file, for a full ROS 2 install. The commands are
the ones scripts/rospo starts here (rospo_bringup.launcher.node_specs).
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def _nodes(context):
    from rospo_bringup.launcher import node_specs
    from rospo_estimator.files import load_graph, load_platform

    graph_file = LaunchConfiguration("graph_file").perform(context)
    platform_file = LaunchConfiguration("platform_file").perform(context)
    params_file = LaunchConfiguration("params_file").perform(context) or None
    load_platform(platform_file)                       # fail here, with one line, on a bad file
    specs = node_specs(load_graph(graph_file), platform_file, LaunchConfiguration("mode").perform(context),
                       float(LaunchConfiguration("sample_time").perform(context)), params_file)
    actions = []
    for spec in specs:
        parameters = [spec.parameters] + ([spec.params_file] if spec.params_file else [])
        actions.append(Node(package=spec.package, executable=spec.executable, name=spec.name,
                            parameters=parameters, output="screen"))
    return actions


def generate_launch_description():
    return LaunchDescription([
        DeclareLaunchArgument("graph_file", description="graph YAML (interfaces.md section 2)"),
        DeclareLaunchArgument("platform_file", description="platform YAML (interfaces.md section 2)"),
        DeclareLaunchArgument("mode", default_value="live", description="live or lockstep"),
        DeclareLaunchArgument("params_file", default_value="", description="estimator parameters"),
        DeclareLaunchArgument("sample_time", default_value="0.01", description="input sample time, s"),
        OpaqueFunction(function=_nodes),
    ])
