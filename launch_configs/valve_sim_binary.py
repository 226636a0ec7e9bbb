"""The `valve_sim` argument of the Python launch files: the binary they start, checked before
anything starts.

valve_sim is a Cargo binary, not an ament package, so a launch file starts it as a process:
`valve_sim` on PATH (`cargo install --path .`) or `valve_sim:=/path/to/valve_sim`. Without it,
launch would fail inside the process action with a Python traceback; the check ends the launch
first with one line (`[ERROR] [launch]: Caught exception in launch ...: no valve_sim binary
...`) saying how to pass it, exit code 1.
"""

import shutil

from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration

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
