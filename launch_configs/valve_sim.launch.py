"""One valve_sim node on a preset's params file.

    ros2 launch launch_configs/valve_sim.launch.py
    ros2 launch launch_configs/valve_sim.launch.py preset:=mpye_5_1_4 namespace:=/arm

valve_sim is a Cargo binary, not an ament package, so it is started as a process: put it on
PATH (`cargo install --path .`) or pass `valve_sim:=/path/to/target/release/valve_sim`.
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


def generate_launch_description():
    # `<PARAMS_DIR>/<preset>.yaml` as a list of substitutions inside a `cmd` item: Humble's and
    # Jazzy's PathJoinSubstitution take only plain items (a nested list is new in Kilted).
    params_file = [PathJoinSubstitution([PARAMS_DIR, LaunchConfiguration("preset")]), ".yaml"]
    return LaunchDescription(
        [
            *valve_sim_argument(),
            DeclareLaunchArgument(
                "preset", default_value=DEFAULT_PRESET, description="preset: params/<preset>.yaml"
            ),
            DeclareLaunchArgument("namespace", default_value="/", description="node namespace"),
            DeclareLaunchArgument("name", default_value="valve_sim", description="node name"),
            ExecuteProcess(
                cmd=[
                    LaunchConfiguration("valve_sim"),
                    "--ros-args",
                    "-r",
                    ["__ns:=", LaunchConfiguration("namespace")],
                    "-r",
                    ["__node:=", LaunchConfiguration("name")],
                    "--params-file",
                    params_file,
                ],
                output="screen",
            ),
        ]
    )
