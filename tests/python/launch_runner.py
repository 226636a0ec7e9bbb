"""Runs one launch file with the `launch` package on PYTHONPATH, as `ros2 launch FILE ARGS` does
(ros2cli is not on PyPI; this is the part of `ros2 launch` that loads and runs the file).

    python launch_runner.py FILE [name:=value ...]

Exits with the launch service's return code; SIGINT shuts the launched processes down.
"""

import sys

from launch import LaunchDescription, LaunchService
from launch.actions import IncludeLaunchDescription
from launch.launch_description_sources import AnyLaunchDescriptionSource


def main(argv: list[str]) -> int:
    path, args = argv[0], [a.split(":=", 1) for a in argv[1:]]
    service = LaunchService(argv=argv[1:])
    source = AnyLaunchDescriptionSource(path)
    service.include_launch_description(
        LaunchDescription([IncludeLaunchDescription(source, launch_arguments=[(k, v) for k, v in args])])
    )
    return service.run()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
