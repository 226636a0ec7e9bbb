"""The `valve_sim` argument of the Python launch files: the binary they start, checked before
anything starts; and the process that starts it with a preset's params file and more.

valve_sim is a Cargo binary, not an ament package, so a launch file starts it as a process:
`valve_sim` on PATH (`cargo install --path .`) or `valve_sim:=/path/to/valve_sim`. Without it,
launch would fail inside the process action with a Python traceback; the check ends the launch
first with one line (`[ERROR] [launch]: Caught exception in launch ...: no valve_sim binary
...`) saying how to pass it, exit code 1.
"""

import os
import shutil

from launch.actions import DeclareLaunchArgument, ExecuteProcess, OpaqueFunction
from launch.substitutions import LaunchConfiguration, PathJoinSubstitution

PARAMS_DIR = os.path.join(os.path.dirname(os.path.abspath(__file__)), "params")

HOW = "put it on PATH (`cargo install --path .`) or pass valve_sim:=/path/to/target/release/valve_sim"


def _check(context):
    binary = LaunchConfiguration("valve_sim").perform(context)
    if shutil.which(binary) is None:
        raise RuntimeError(f"no valve_sim binary `{binary}` (not on PATH, or not an executable file): {HOW}")
    return None


def valve_sim_argument():
    """The `valve_sim` launch argument and its check: the first entries of a launch file."""
    return [
        DeclareLaunchArgument("valve_sim", default_value="valve_sim", description="valve_sim binary: a name on PATH or a path"),
        OpaqueFunction(function=_check),
    ]


def valve_sim_process(name, namespace, params_files, *ros_args):
    """The valve_sim process `name`: in the namespace of the launch argument `namespace`, with
    params/<preset>.yaml (launch argument `preset`), then each of `params_files`, then
    `ros_args` (`-p`, `name:=value` items)."""
    files = []
    for path in params_files:
        files += ["--params-file", path]
    return ExecuteProcess(
        name=name,
        cmd=[
            LaunchConfiguration("valve_sim"),
            "--ros-args",
            "-r",
            ["__ns:=", LaunchConfiguration(namespace)],
            "--params-file",
            # A list of substitutions inside a `cmd` item, not a nested list inside
            # PathJoinSubstitution (Kilted only): runs on Humble, Jazzy and Kilted.
            [PathJoinSubstitution([PARAMS_DIR, LaunchConfiguration("preset")]), ".yaml"],
            *files,
            *ros_args,
        ],
        output="screen",
    )
