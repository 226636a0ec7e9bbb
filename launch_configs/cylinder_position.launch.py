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
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration

# The shared `valve_sim` argument and process, next to this file (launch loads this file by its path).
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from valve_sim_binary import PARAMS_DIR, valve_sim_argument, valve_sim_process  # noqa: E402

DEFAULT_PRESET = "mpye_5_1_8_hf"
POSITION_PARAMS = "cylinder_position.yaml"


def generate_launch_description():
    node = valve_sim_process(
        "cylinder", "namespace", [os.path.join(PARAMS_DIR, POSITION_PARAMS)], "-p", ["joint:=", LaunchConfiguration("joint")]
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
