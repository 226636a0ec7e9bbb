"""The cylinder of cylinder.launch.py in position mode: one valve_sim node, one valve on a
DSNU-25 cylinder whose `control` is `position`, so the joint's position servo drives it. Targets
come in on /joint_commands (sensor_msgs/JointState, m) or as a trajectory on the node's
~/follow_joint_trajectory (control_msgs/action/FollowJointTrajectory): what MoveIt and
ros2_control send with the files in description/cylinder/. The joint (default `cylinder`) is on
/joint_states, with the default namespace.

    ros2 launch launch_configs/cylinder_position.launch.py valve_sim:=target/release/valve_sim

The node loads the preset's params file, then params/cylinder_position.yaml (the cylinder and
the valve's control), then the joint's name.
"""

import os
import sys

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution

# The shared `valve_sim` argument, next to this file (launch loads this file by its path).
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from valve_sim_binary import valve_sim_argument  # noqa: E402

PARAMS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "params")
DEFAULT_PRESET = "mpye_5_1_8_hf"
POSITION_PARAMS = "cylinder_position.yaml"


def generate_launch_description():
    node = ExecuteProcess(
        name="cylinder",
        cmd=[
            LaunchConfiguration("valve_sim"),
            "--ros-args",
            "-r",
            ["__ns:=", LaunchConfiguration("namespace")],
            "--params-file",
            [PathJoinSubstitution([PARAMS_DIR, LaunchConfiguration("preset")]), ".yaml"],
            "--params-file",
            os.path.join(PARAMS_DIR, POSITION_PARAMS),
            "-p",
            ["joint:=", LaunchConfiguration("joint")],
        ],
        output="screen",
    )
    return LaunchDescription(
        [
            *valve_sim_argument(),
            DeclareLaunchArgument("preset", default_value=DEFAULT_PRESET, description="valve preset"),
            DeclareLaunchArgument("namespace", default_value="/", description="node namespace"),
            DeclareLaunchArgument("joint", default_value="cylinder", description="joint name on joint_states"),
            node,
        ]
    )
