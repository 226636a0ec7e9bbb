"""Every launch file in launch_configs/ runs with the `launch` of Humble, Jazzy and newer.

`ros2 launch` is not on PyPI, but ros2/launch is pure Python and runs on the rclpy wheels:
tests/setup_env.sh installs each branch from a ros2/launch repository when one is at hand
(VALVE_SIM_LAUNCH_GIT) and these tests skip, saying why, when none is. Each case loads the file
through launch's own loader (tests/python/launch_runner.py), waits until every node the file
starts reports the namespace it was given (and, for a one-node file, until the real rclpy peer
sees it, and its parameters that the start-up line does not show are as the file sets them),
then interrupts launch as ^C does and expects every process to finish cleanly.
"""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

import pytest

import harness
import node_support as ns

REPO = Path(__file__).resolve().parents[2]
LAUNCH = REPO / "launch_configs"
RUNNER = Path(__file__).with_name("launch_runner.py")


def _prefixes() -> dict[str, str]:
    spec = os.environ.get("VALVE_SIM_LAUNCH_PREFIXES", "")
    return dict(item.split("=", 1) for item in spec.split())


BRANCHES = ("humble", "jazzy", "rolling")
# file, its arguments, and the (name, namespace) of every node it must start with what its
# start-up line says (the valves of a terminal and its topics)
CASES = {
    "valve_sim": (
        ["namespace:=/launch_test", "preset:=mpye_5_m5"],
        [("valve_sim", "/launch_test", ["subscribes /launch_test/command_voltage"])],
    ),
    # One node serving both valves (a terminal); each valve has the topics a node of its own
    # would have; their muscles drive the joint.
    "muscle_pair": (
        ["pair:=/arm/elbow", "preset:=mpye_5_1_8_lf"],
        [
            (
                "valve_sim",
                "/arm/elbow",
                [
                    "valves flexor, extensor",
                    "subscribes /arm/elbow/command_voltages",
                    "publishes /arm/elbow/joint_states (sensor_msgs/JointState: elbow (muscle_pair on flexor, extensor))",
                ],
            )
        ],
    ),
    # One valve on a DSNU-25 cylinder, its joint renamed.
    "cylinder": (
        ["namespace:=/lift", "joint:=z_axis"],
        [
            (
                "valve_sim",
                "/lift",
                [
                    "10 substeps",
                    "subscribes /lift/command_voltage",
                    "publishes /lift/joint_states (sensor_msgs/JointState: z_axis (cylinder))",
                ],
            )
        ],
    ),
    "terminal": (
        ["namespace:=/hand"],
        [("valve_sim", "/hand", ["valves thumb, index, middle", "publishes /hand/states"])],
    ),
    # The two files above in position mode (the joint's servo drives the valves): the same
    # node, its valves' `control` position (PARAMS).
    "muscle_pair_position": (
        ["pair:=/arm/elbow"],
        [
            (
                "valve_sim",
                "/arm/elbow",
                ["publishes /arm/elbow/joint_states (sensor_msgs/JointState: elbow (muscle_pair on flexor, extensor))"],
            )
        ],
    ),
    "cylinder_position": (
        ["namespace:=/lift"],
        [("valve_sim", "/lift", ["publishes /lift/joint_states (sensor_msgs/JointState: cylinder (cylinder))"])],
    ),
}
# The parameters a one-node file sets that its start-up line does not show, as the node reports
# them on its parameter services (every other file leaves each valve's `control` at voltage).
PARAMS = {
    "muscle_pair": {"flexor.control": "voltage", "extensor.control": "voltage"},
    "cylinder": {"control": "voltage"},
    "muscle_pair_position": {"flexor.control": "position", "extensor.control": "position"},
    "cylinder_position": {"control": "position"},
}


@pytest.mark.parametrize("fmt", ["py", "xml"])
@pytest.mark.parametrize("case", sorted(CASES))
@pytest.mark.parametrize("branch", BRANCHES)
def test_launch_file_starts_every_node_and_stops_cleanly(branch, case, fmt, procs, ros):
    prefix = _prefixes().get(branch)
    if prefix is None:
        pytest.skip(f"no `launch` of branch {branch} installed: set VALVE_SIM_LAUNCH_GIT to a clone of ros2/launch (docs/testing.md)")
    args, nodes = CASES[case]
    env = {
        "PYTHONPATH": f"{prefix}:{os.environ.get('PYTHONPATH', '')}",
        "AMENT_PREFIX_PATH": f"{prefix}:{os.environ.get('AMENT_PREFIX_PATH', '')}",
    }
    launch = procs.start(
        [sys.executable, str(RUNNER), str(LAUNCH / f"{case}.launch.{fmt}"), f"valve_sim:={harness.valve_sim_bin()}", *args],
        env=env,
        name=f"launch-{branch}-{case}-{fmt}",
    )
    try:
        # Each node says where it runs: launch gave it the namespace and the params files.
        for _name, _namespace, said in nodes:
            for started in said:
                harness.wait_until(
                    lambda: started in launch.stdout() + launch.stderr(), what=f"`{started}` in launch's output", procs=[launch]
                )
        # A peer sees it. (Two valve_sim processes started together: the Fast DDS peer has been
        # seen to miss one of them for more than 20 s, so the graph check is for one node.)
        if len(nodes) == 1:
            ros.wait_for_node(*nodes[0][:2], procs=[launch])
            expected = PARAMS.get(case, {})
            if expected:
                got = ns.get_params(ros, list(expected), node=ns.fqn(*nodes[0][:2]))
                assert got == expected, launch.log()
        code, _ = launch.stop(signal.SIGINT, timeout=15.0)
    finally:
        # launch's children share its session: none may outlive a failed case.
        try:
            os.killpg(launch.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
    assert code == 0, launch.log()
    finished = (launch.stdout() + launch.stderr()).count("process has finished cleanly")
    assert finished == len(nodes), launch.log()


@pytest.mark.parametrize("case", sorted(CASES))
def test_a_python_launch_file_without_the_binary_says_how_to_pass_it_without_a_traceback(case, procs):
    # Followed without `valve_sim` on PATH, `ros2 launch ... muscle_pair.launch.py` printed a
    # Python traceback from inside the process action.
    prefix = next(iter(_prefixes().values()), None)
    if prefix is None:
        pytest.skip("no `launch` installed: set VALVE_SIM_LAUNCH_GIT to a clone of ros2/launch (docs/testing.md)")
    env = {
        "PYTHONPATH": f"{prefix}:{os.environ.get('PYTHONPATH', '')}",
        "AMENT_PREFIX_PATH": f"{prefix}:{os.environ.get('AMENT_PREFIX_PATH', '')}",
        # No valve_sim on PATH: only the system's directories.
        "PATH": "/usr/bin:/bin",
    }
    launch = procs.start([sys.executable, str(RUNNER), str(LAUNCH / f"{case}.launch.py")], env=env, name=f"launch-{case}-no-binary")
    code = launch.wait(timeout=60.0)
    out = launch.stdout() + launch.stderr()
    assert code == 1, launch.log()
    assert "no valve_sim binary `valve_sim`" in out and "valve_sim:=/path/to/target/release/valve_sim" in out, out
    assert "Traceback" not in out, out
