"""Two valves driving an antagonistic pneumatic muscle pair, in separate namespaces:
<pair>/flexor/valve_sim and <pair>/extensor/valve_sim, each with its own topics
(<pair>/flexor/command_voltage, <pair>/extensor/chamber_pressure, ...).

    ros2 launch launch_configs/muscle_pair.launch.py pair:=/arm/elbow preset:=mpye_5_1_8_lf

Each valve loads the preset's params file, then params/muscle_pair.yaml (watchdog, one chamber).
"""

import os

from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, ExecuteProcess
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution

PARAMS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "params")
DEFAULT_PRESET = "mpye_5_1_8_hf"
PAIR_PARAMS = "muscle_pair.yaml"
MUSCLES = ("flexor", "extensor")


def valve(muscle):
    return ExecuteProcess(
        name=muscle,
        cmd=[
            LaunchConfiguration("valve_sim"),
            "--ros-args",
            "-r",
            ["__ns:=", LaunchConfiguration("pair"), "/", muscle],
            "--params-file",
            # A list of substitutions inside a `cmd` item, not a nested list inside
            # PathJoinSubstitution (Kilted only): runs on Humble, Jazzy and Kilted.
            [PathJoinSubstitution([PARAMS_DIR, LaunchConfiguration("preset")]), ".yaml"],
            "--params-file",
            os.path.join(PARAMS_DIR, PAIR_PARAMS),
        ],
        output="screen",
    )


def generate_launch_description():
    return LaunchDescription(
        [
            DeclareLaunchArgument("valve_sim", default_value="valve_sim", description="valve_sim binary"),
            DeclareLaunchArgument("preset", default_value=DEFAULT_PRESET, description="preset of both valves"),
            DeclareLaunchArgument("pair", default_value="/muscle_pair", description="namespace of the pair"),
            *[valve(m) for m in MUSCLES],
        ]
    )
