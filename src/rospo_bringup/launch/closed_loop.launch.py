"""ros2 launch rospo_bringup closed_loop.launch.py [scenario:=rospo_noisy] [duration:=200.0]
                                                 [mode:=lockstep] [out_dir:=DIR]

The closed loop of interfaces.md section 6 for a full ROS 2 install: the simulated platform,
the bridge and one agent per robot with control on, the graph `scripts/rospo closed-loop`
starts (rospo_bringup.launch_plan.closed_loop_nodes, which the tests check). Echo
/rospo/sim/com_twist against /rospo/reference to watch it track.
"""
from rospo_bringup.launch_actions import description
from rospo_bringup.launch_plan import CLOSED_LOOP_ARGUMENTS, closed_loop_nodes


def generate_launch_description():
    return description(CLOSED_LOOP_ARGUMENTS, closed_loop_nodes)
