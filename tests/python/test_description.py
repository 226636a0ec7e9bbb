"""The robot descriptions in description/ describe the node as it runs.

For each description (the muscle-pair elbow, the cylinder axis) the real node starts in
lock-step with the params files of its position-mode launch file (launch_configs/
*_position.launch.*: the preset's file and params/*_position.yaml), steps a few ticks and
stops; `valve_sim replay --info` on its recording says, from the recorded
parameters, which joints the node drives, how (`control position`) and between which end stops.
The URDF (read with urdf_parser_py, the parser of ROS's own Python tools) must name the same
joints, of the type their units say (rad: revolute, m: prismatic), with limits equal to the end
stops; its <ros2_control> block must run TopicBasedSystem on the node's joint_commands and
joint_states; MoveIt's controller file must send the node's joints to the node's
~/follow_joint_trajectory; ros2_controllers.yaml must drive the same joints. A URDF whose limit
is off by 1e-6 is caught.
"""

from __future__ import annotations

import math
import re
import signal
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import pytest
import yaml
from urdf_parser_py.urdf import URDF

import harness
import node_support as ns

REPO = Path(__file__).resolve().parents[2]
DESCRIPTION = REPO / "description"
PARAMS = REPO / "launch_configs" / "params"
PRESET = "mpye_5_1_8_hf"  # the launch files' default
TOLERANCE = 1e-9
JOINT_TYPE = {"rad": "revolute", "m": "prismatic"}  # by the unit of the joint's position

# The node arguments of each position-mode launch file at its defaults (root namespace, node
# `valve_sim`): the preset's params file, then the file of the joint in position mode.
NODE_ARGS = {
    "elbow": ["--params-file", str(PARAMS / f"{PRESET}.yaml"), "--params-file", str(PARAMS / "muscle_pair_position.yaml")],
    "cylinder": [
        "--params-file", str(PARAMS / f"{PRESET}.yaml"),
        "--params-file", str(PARAMS / "cylinder_position.yaml"),
        "-p", "joint:=cylinder",
    ],
}  # fmt: skip


@dataclass
class NodeJoint:
    control: str
    lo: float
    hi: float
    unit: str


@dataclass
class NodeRun:
    node_name: str
    joint_states: str
    joints: dict[str, NodeJoint]


def node_run(info: str) -> NodeRun:
    """The node's name, its joint_states topic and its joints, from `replay --info`."""
    run = re.search(r"^run:\s+node `([^`]+)` in namespace `([^`]+)`", info, re.M)
    topic = re.search(r"^joints:\s+on `([^`]+)`", info, re.M)
    assert run and topic, info
    joints = {
        name: NodeJoint(control, float(lo), float(hi), unit)
        for name, control, lo, hi, unit in re.findall(
            r"^  (\w+)  .*\n    control (\w+), range (\S+?)\.\.(\S+) (\S+)$", info, re.M
        )
    }
    return NodeRun(run.group(1), topic.group(1), joints)


def urdf_mismatches(urdf_xml: str, node: NodeRun) -> list[str]:
    """What the URDF says differently from the node about its joints and topics (empty: none)."""
    robot = URDF.from_xml_string(urdf_xml)
    moving = {j.name: j for j in robot.joints if j.type != "fixed"}
    out = []
    if set(moving) != set(node.joints):
        out.append(f"joints {sorted(moving)}, the node's {sorted(node.joints)}")
    for name in sorted(set(moving) & set(node.joints)):
        j, n = moving[name], node.joints[name]
        if j.type != JOINT_TYPE[n.unit]:
            out.append(f"{name}: type {j.type}, the node's position is in {n.unit}: {JOINT_TYPE[n.unit]}")
        if not (math.isclose(j.limit.lower, n.lo, abs_tol=TOLERANCE) and math.isclose(j.limit.upper, n.hi, abs_tol=TOLERANCE)):
            out.append(f"{name}: limits {j.limit.lower}..{j.limit.upper}, the node's end stops {n.lo!r}..{n.hi!r} {n.unit}")
        if n.control != "position":
            out.append(f"{name}: the node runs it in control {n.control}, not position")
    out += ros2_control_mismatches(ET.fromstring(urdf_xml), node)
    return out


def ros2_control_mismatches(robot: ET.Element, node: NodeRun) -> list[str]:
    """The <ros2_control> block: TopicBasedSystem on the node's topics, a position command and
    position, velocity and effort states for each of the node's joints."""
    blocks = robot.findall("ros2_control")
    if len(blocks) != 1:
        return [f"{len(blocks)} <ros2_control> blocks, expected 1"]
    hw = blocks[0].find("hardware")
    params = {p.get("name"): p.text for p in hw.findall("param")}
    namespace = node.joint_states.rsplit("/", 1)[0]
    expected = {"joint_commands_topic": f"{namespace}/joint_commands", "joint_states_topic": node.joint_states}
    out = []
    if hw.findtext("plugin") != "topic_based_ros2_control/TopicBasedSystem":
        out.append(f"plugin {hw.findtext('plugin')}")
    out += [f"{k} = {params.get(k)}, the node's {v}" for k, v in expected.items() if params.get(k) != v]
    joints = {j.get("name"): j for j in blocks[0].findall("joint")}
    if set(joints) != set(node.joints):
        out.append(f"ros2_control joints {sorted(joints)}, the node's {sorted(node.joints)}")
    for name, j in joints.items():
        commands = [c.get("name") for c in j.findall("command_interface")]
        states = [s.get("name") for s in j.findall("state_interface")]
        if commands != ["position"] or states != ["position", "velocity", "effort"]:
            out.append(f"{name}: command interfaces {commands}, state interfaces {states}")
    return out


def run_node(valve_sim, ros, workdir: Path, name: str) -> NodeRun:
    p = ns.lockstep(valve_sim, ros, *NODE_ARGS[name], "-p", "record:=true")
    ns.step(ros, math.nan, 5, procs=[p])
    p.stop_cleanly(signal.SIGTERM)
    r = harness.replay("--info", harness.recording(workdir))
    assert r.returncode == 0, r.stdout + r.stderr
    return node_run(r.stdout)


@pytest.mark.parametrize("name", sorted(NODE_ARGS))
def test_a_description_names_the_nodes_joints_with_its_end_stops_topics_and_action(name, valve_sim, ros, workdir):
    node = run_node(valve_sim, ros, workdir, name)
    assert list(node.joints) == [name], node
    urdf = (DESCRIPTION / name / f"{name}.urdf").read_text()
    assert urdf_mismatches(urdf, node) == []

    # A limit off by 1e-6 is a mismatch.
    lo = node.joints[name].lo
    wrong = re.sub(r'lower="[^"]*"', f'lower="{lo - 1e-6!r}"', urdf, count=1)
    assert wrong != urdf
    (bad,) = urdf_mismatches(wrong, node)
    assert f"{name}: limits" in bad, bad

    # MoveIt sends the node's joints to <node>/follow_joint_trajectory: the node's own action.
    moveit = yaml.safe_load((DESCRIPTION / name / "moveit_controllers.yaml").read_text())
    assert moveit["moveit_controller_manager"] == "moveit_simple_controller_manager/MoveItSimpleControllerManager"
    simple = moveit["moveit_simple_controller_manager"]
    assert simple["controller_names"] == [node.node_name]
    controller = simple[node.node_name]
    assert controller == {
        "type": "FollowJointTrajectory",
        "action_ns": "follow_joint_trajectory",
        "default": True,
        "joints": list(node.joints),
    }

    # ros2_control's joint_trajectory_controller drives the same joints through the URDF's
    # position command interface.
    controllers = yaml.safe_load((DESCRIPTION / name / "ros2_controllers.yaml").read_text())
    jtc = controllers["joint_trajectory_controller"]["ros__parameters"]
    assert jtc["joints"] == list(node.joints) and jtc["command_interfaces"] == ["position"], jtc
