"""The muscle pair of muscle_pair.launch.py in position mode: ONE valve_sim node,
<pair>/valve_sim, serving `flexor` and `extensor`, whose muscles drive the joint `elbow`; both
valves' `control` is `position`, so the joint's position servo drives them. Targets come in on
<pair>/joint_commands (sensor_msgs/JointState, rad) or as a trajectory on the node's
~/follow_joint_trajectory (control_msgs/action/FollowJointTrajectory): what MoveIt and
ros2_control send with the files in description/elbow/. The joint is on <pair>/joint_states.

    ros2 launch launch_configs/muscle_pair_position.launch.py valve_sim:=target/release/valve_sim

The node loads the preset's params file, then params/muscle_pair_position.yaml (the valves, the
joint and their control).
"""

import os
import sys

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument

# The shared `valve_sim` argument and process, next to this file (launch loads this file by its path).
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from valve_sim_binary import PARAMS_DIR, valve_sim_argument, valve_sim_process  # noqa: E402

DEFAULT_PRESET = "mpye_5_1_8_hf"
POSITION_PARAMS = "muscle_pair_position.yaml"


def generate_launch_description():
    node = valve_sim_process("muscle_pair", "pair", [os.path.join(PARAMS_DIR, POSITION_PARAMS)])
    return LaunchDescription(
        [
            *valve_sim_argument(),
            DeclareLaunchArgument("preset", default_value=DEFAULT_PRESET, description="preset of both valves"),
            DeclareLaunchArgument("pair", default_value="/", description="namespace of the pair"),
            node,
        ]
    )
