"""A valve terminal: ONE valve_sim node, <namespace>/valve_sim, serving the valves of
params/gripper.yaml (thumb, index, middle), each with its own params file
params/gripper/<valve>.yaml, after the preset's file (params/<preset>.yaml). Topics <namespace>/<valve>/command_voltage, <namespace>/states,
<namespace>/command_voltages.

    ros2 launch launch_configs/terminal.launch.py namespace:=/hand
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
TERMINAL_PARAMS = "gripper.yaml"
# The valves of params/gripper.yaml, each with params/gripper/<valve>.yaml.
VALVES = ("thumb", "index", "middle")


def generate_launch_description():
    valve_files = [os.path.join(PARAMS_DIR, "gripper", f"{valve}.yaml") for valve in VALVES]
    node = valve_sim_process("terminal", "namespace", [os.path.join(PARAMS_DIR, TERMINAL_PARAMS), *valve_files])
    return LaunchDescription(
        [
            *valve_sim_argument(),
            DeclareLaunchArgument("namespace", default_value="/gripper", description="namespace of the terminal"),
            DeclareLaunchArgument("preset", default_value=DEFAULT_PRESET, description="preset of the valves without their own"),
            node,
        ]
    )
