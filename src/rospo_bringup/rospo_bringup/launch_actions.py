"""launch_ros actions for a launch plan (launch_plan.py). Imported by the launch files only:
ros2 launch and launch_ros exist in a full ROS 2 install, not in this checkout's venv."""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def description(arguments, plan) -> LaunchDescription:
    """Every argument declared and described; the nodes the plan gives for their values, each
    process labelled with its node's name."""
    def nodes(context):
        values = {name: LaunchConfiguration(name).perform(context) for name, _, _ in arguments}
        return [Node(package=s.package, executable=s.executable, name=s.name, exec_name=s.name,
                     parameters=[s.parameters] + ([s.params_file] if s.params_file else []), output="screen")
                for s in plan(**values)]

    declared = [DeclareLaunchArgument(name, description=text, **({} if default is None else {"default_value": default}))
                for name, default, text in arguments]
    return LaunchDescription(declared + [OpaqueFunction(function=nodes)])
