"""The node in the ROS graph as rcl nodes are: its logger name, what it shows on `/clock`, and
that it leaves the graph at once when it stops."""

from __future__ import annotations

import signal

import pytest

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import Log
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_srvs.srv import Trigger

import harness
import node_support as ns

ROSOUT_QOS = QoSProfile(
    depth=100,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


def _endpoints(ros: harness.RosPeer, topic: str) -> list:
    """Publishers and subscriptions on `topic` of anyone but the peer itself."""
    mine = ros.node.get_name()
    every = ros.node.get_publishers_info_by_topic(topic) + ros.node.get_subscriptions_info_by_topic(topic)
    return [e for e in every if e.node_name != mine]


def _describe(endpoints: list) -> list[tuple[str, str, str]]:
    return [(e.node_namespace, e.node_name, e.topic_type) for e in endpoints]


def _wait_until_running(ros: harness.RosPeer, p: harness.ManagedProcess) -> None:
    """Until the first /diagnostics message: every task of the node (and whatever a spinner
    would create) has run for a second by then."""
    ros.subscribe("/diagnostics", DiagnosticArray).wait_for_count(1, procs=[p])


def test_logger_is_named_as_rcl_names_it_on_the_console_and_in_rosout(valve_sim, ros):
    # It was the fully qualified name `[/arm/valve_sim]`; rcl's logger is `arm.valve_sim`.
    rosout = ros.subscribe("/rosout", Log, ROSOUT_QOS)
    p = ns.start(valve_sim, ros, "-r", "__ns:=/arm", "-p", "record:=false", ns="/arm")
    # This node's start-up line (other tests' nodes may log on /rosout too).
    started = rosout.wait_for(lambda m: "subscribes /arm/command_voltage " in m.msg, procs=[p])
    assert started.name == "arm.valve_sim"
    harness.wait_until(lambda: "valve_sim started" in p.stderr(), what="the start-up line", procs=[p])
    line = next(line for line in p.stderr().splitlines() if "valve_sim started" in line)
    assert line.startswith("[INFO] [") and "] [arm.valve_sim]: valve_sim started" in line, line


def test_per_logger_log_level_matches_the_dotted_logger_name(valve_sim, ros):
    # `--log-level arm.valve_sim:=warn` was ignored (only `valve_sim:=` matched).
    p = ns.start(valve_sim, ros, "-r", "__ns:=/arm", "-p", "record:=false", "--log-level", "arm.valve_sim:=warn", ns="/arm")
    code, _ = p.stop(signal.SIGINT, timeout=5.0)
    assert code == 0, p.log()
    assert "[INFO]" not in p.stderr(), p.stderr()


def test_wall_mode_has_no_endpoint_on_clock(valve_sim, ros):
    # ros2-client's Spinner subscribed /clock as builtin_interfaces/msg/Time in every mode.
    p = ns.start(valve_sim, ros, "-p", "record:=false")
    _wait_until_running(ros, p)
    assert _describe(_endpoints(ros, "/clock")) == []


def test_sim_mode_clock_carries_only_rosgraph_clock(valve_sim, ros):
    # `ros2 topic echo /clock` failed: "more than one type" (the Spinner's Time subscription).
    p = ns.start(valve_sim, ros, "-p", "record:=false", "-p", "clock_mode:=sim")
    ros.wait_for_topic("/clock", "rosgraph_msgs/msg/Clock", procs=[p])
    _wait_until_running(ros, p)
    endpoints = _describe(_endpoints(ros, "/clock"))
    assert endpoints == [("/", "valve_sim", "rosgraph_msgs/msg/Clock")], endpoints
    assert ros.topics()["/clock"] == ["rosgraph_msgs/msg/Clock"]


NODE_TOPICS = [
    "/spool_position",
    "/mass_flow",
    "/chamber_pressure",
    "/state",
    "/command_voltage",
    "/diagnostics",
    "/parameter_events",
    "/rosout",
]


def test_no_ghost_topics_after_sigint(valve_sim, ros):
    # The node left `ros2 node list` at once, but its endpoints stayed for ~50 s as
    # `_NODE_NAME_UNKNOWN_` (until the participant's lease ran out): rustdds' disposes carry no
    # key hash, which Fast DDS needs; the node sends one more participant dispose with it
    # (src/node/dispose, docs/upstream-rustdds-dispose.md).
    p = ns.start(valve_sim, ros, "-p", "record:=false")
    _wait_until_running(ros, p)
    harness.wait_until(lambda: all(_endpoints(ros, t) for t in NODE_TOPICS), what="the node's endpoints", procs=[p])
    reset = ros.node.create_client(Trigger, "/valve_sim/reset")
    harness.wait_until(reset.service_is_ready, what="~/reset")
    code, _ = p.stop(signal.SIGINT, timeout=5.0)
    assert code == 0, p.log()

    def left() -> dict:
        return {t: _describe(e) for t in NODE_TOPICS if (e := _endpoints(ros, t))}

    # A few seconds, far below the lease: the peer forgets the endpoints as soon as their
    # disposes (or the participant's) arrive.
    harness.wait_until(
        lambda: not left() and not reset.service_is_ready(), timeout=5.0, what=lambda: f"none of the node's endpoints (left: {left()})"
    )
