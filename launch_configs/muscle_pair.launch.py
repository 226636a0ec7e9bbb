"""An antagonistic pneumatic muscle pair: ONE valve_sim node, <pair>/valve_sim, serving two
valves, `flexor` and `extensor`, advanced in the same tick of one loop. Each valve's topics:
<pair>/flexor/command_voltage, <pair>/extensor/chamber_pressure, ...; and the
terminal's <pair>/states and <pair>/command_voltages. The two muscles (DMSP-20) drive one
revolute joint, <joint> (default elbow), published on <pair>/joint_states (rad, rad/s, N m).

    ros2 launch launch_configs/muscle_pair.launch.py pair:=/arm/elbow preset:=mpye_5_1_8_lf

The node loads the preset's params file (the preset of both valves), then params/muscle_pair.yaml
(the valves list; each valve one chamber, watchdog 0.5 s; 10 substeps, a margin over the
presets' 4), then the joint:
`joints:=[<joint>]`, `<joint>.actuator:=muscle_pair`, `<joint>.valves:=[flexor,extensor]`.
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
PAIR_PARAMS = "muscle_pair.yaml"


def generate_launch_description():
    joint = LaunchConfiguration("joint")
    node = valve_sim_process(
        "muscle_pair",
        "pair",
        [os.path.join(PARAMS_DIR, PAIR_PARAMS)],
        "-p",
        ["joints:=[", joint, "]"],
        "-p",
        [joint, ".actuator:=muscle_pair"],
        "-p",
        [joint, ".valves:=[flexor,extensor]"],
    )
    return LaunchDescription(
        [
            *valve_sim_argument(),
            DeclareLaunchArgument("preset", default_value=DEFAULT_PRESET, description="preset of both valves"),
            DeclareLaunchArgument("pair", default_value="/", description="namespace of the pair"),
            DeclareLaunchArgument("joint", default_value="elbow", description="joint name on joint_states"),
            node,
        ]
    )
