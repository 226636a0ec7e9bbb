"""One valve_sim node: one valve on a Festo DSNU-25 type double-acting cylinder. Topics
/command_voltage (std_msgs/Float64, V) in; /state, ... and /joint_states
(sensor_msgs/JointState: joint `cylinder`, position m, velocity m/s, effort N) out, with the
default namespace.

    ros2 launch launch_configs/cylinder.launch.py joint:=lift namespace:=/arm

The node loads the preset's params file, then params/cylinder.yaml (actuator cylinder, both
chambers, 10 substeps), then the joint's name.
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
CYLINDER_PARAMS = "cylinder.yaml"


def generate_launch_description():
    node = valve_sim_process(
        "cylinder", "namespace", [os.path.join(PARAMS_DIR, CYLINDER_PARAMS)], "-p", ["joint:=", LaunchConfiguration("joint")]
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
