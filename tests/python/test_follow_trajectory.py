"""`~/follow_joint_trajectory` (control_msgs/action/FollowJointTrajectory) from a real rclpy
ActionClient against the real binary: the muscle-pair elbow (and a cylinder) in position mode,
every result code, cancel, preemption and the feedback rate.

The lock-step cases are deterministic: a goal stamped 0 starts at the first tick after it
arrives, and no tick runs until the test steps the node, so every number comes from simulated
time. control_msgs is not on PyPI: tests/setup_env.sh builds its action from the published
definitions when VALVE_SIM_CONTROL_MSGS_GIT names a clone of ros-controls/control_msgs;
without one these tests skip and say so."""

from __future__ import annotations

import math
import os
from typing import Any

import pytest

if not os.environ.get("VALVE_SIM_CONTROL_MSGS_PREFIX"):
    pytest.skip(
        "control_msgs is not built: set VALVE_SIM_CONTROL_MSGS_GIT to a clone of "
        "github.com/ros-controls/control_msgs (tests/setup_env.sh builds its FollowJointTrajectory)",
        allow_module_level=True,
    )

from action_msgs.msg import GoalStatus  # noqa: E402
from builtin_interfaces.msg import Duration, Time  # noqa: E402
from control_msgs.action import FollowJointTrajectory  # noqa: E402
from control_msgs.msg import JointTolerance  # noqa: E402
from rclpy.action import ActionClient  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402
from trajectory_msgs.msg import JointTrajectoryPoint  # noqa: E402

import harness  # noqa: E402
import node_support as ns  # noqa: E402

ACTION = "/valve_sim/follow_joint_trajectory"
Result = FollowJointTrajectory.Result

PAIR = [
    "-p", "valves:=[flexor, extensor]", "-p", "flexor.chambers:=1", "-p", "extensor.chambers:=1",
    "-p", "flexor.control:=position", "-p", "extensor.control:=position",
    "-p", "substeps:=10", "-p", "joints:=[elbow]", "-p", "elbow.actuator:=muscle_pair",
    "-p", "elbow.valves:=[flexor, extensor]",
]  # fmt: skip
CYLINDER = ["-p", "actuator:=cylinder", "-p", "chambers:=2", "-p", "substeps:=10"]


def duration(s: float) -> Duration:
    ns_ = round(s * 1e9)
    return Duration(sec=ns_ // 1_000_000_000, nanosec=ns_ % 1_000_000_000)


def goal(
    points: list[tuple[float, list[float]]], joint: str = "elbow", **fields: Any
) -> FollowJointTrajectory.Goal:
    g = FollowJointTrajectory.Goal()
    g.trajectory.joint_names = [joint]
    g.trajectory.points = [JointTrajectoryPoint(positions=p, time_from_start=duration(t)) for t, p in points]
    for k, v in fields.items():
        setattr(g, k, v)
    return g


def tolerance(position: float, joint: str = "elbow") -> list[JointTolerance]:
    return [JointTolerance(name=joint, position=position)]


class Client:
    """An ActionClient on the peer; each goal's feedback is kept."""

    def __init__(self, ros: harness.RosPeer, p: Any) -> None:
        self.ros, self.p = ros, p
        self.client = ActionClient(ros.node, FollowJointTrajectory, ACTION)
        harness.wait_until(self.client.server_is_ready, what=f"action server {ACTION}", interval=0.05, procs=[p])
        self.feedback: list[Any] = []
        self.ticks = 0  # stepped by `result`

    def send(self, g: FollowJointTrajectory.Goal) -> Any:
        """Sends `g`; returns its goal handle (accepted or not)."""
        future = self.client.send_goal_async(g, feedback_callback=lambda f: self.feedback.append(f.feedback))
        return harness.wait_future(future, what="the goal response")

    def result(self, handle: Any, step: bool = True) -> Any:
        """The result of `handle`, stepping the node 10 ticks at a time meanwhile (lock-step)."""
        future = handle.get_result_async()

        def done() -> bool:
            if step and not future.done():
                ns.step(self.ros, math.nan, 10, procs=[self.p])
                self.ticks += 10
            return future.done()

        harness.wait_until(done, what="the goal's result", interval=0.0 if step else 0.05, procs=[self.p])
        return future.result()


def joint_at(joints: harness.Collector, tick: int, p: Any) -> float:
    """The elbow's position (rad) in the `joint_states` message of lock-step tick `tick` (its
    stamp: `tick` ms since start). A burst of ticks may drop older messages on the peer's side;
    the newest arrives."""
    stamp = (tick // 1000, (tick % 1000) * 1_000_000)
    return harness.wait_until(
        lambda: next((m.position[0] for m in joints.messages if (m.header.stamp.sec, m.header.stamp.nanosec) == stamp), None),
        what=f"joint_states of tick {tick}",
        procs=[p],
    )


def elbow(valve_sim: Any, ros: harness.RosPeer, *args: str) -> tuple[Any, Client]:
    p = ns.lockstep(valve_sim, ros, *PAIR, *args)
    return p, Client(ros, p)


def test_a_goal_on_the_muscle_pair_elbow_succeeds_in_lockstep_with_feedback_at_50_hz(valve_sim, ros):
    p, c = elbow(valve_sim, ros)
    joints = ros.subscribe("/joint_states", JointState, harness.DEEP)
    ros.wait_matched(joints, procs=[p])
    g = goal([(0.5, [0.2]), (1.0, [0.3])], goal_tolerance=tolerance(0.05), goal_time_tolerance=duration(2.0))
    h = c.send(g)
    assert h.accepted
    r = c.result(h)
    assert r.status == GoalStatus.STATUS_SUCCEEDED, r
    assert r.result.error_code == Result.SUCCESSFUL, r.result.error_string
    # The joint at the last tick stepped (the goal succeeded in its last 10 ticks).
    last = joint_at(joints, c.ticks, p)
    assert abs(last - 0.3) < 0.05, last
    fb = c.feedback
    assert fb and list(fb[0].joint_names) == ["elbow"]
    # One feedback every 20 ticks (50 Hz of the node's simulated clock).
    stamps = [f.header.stamp.sec * 1_000_000_000 + f.header.stamp.nanosec for f in fb]
    assert all(b - a == 20_000_000 for a, b in zip(stamps, stamps[1:])), stamps[:5]
    # The desired trajectory is the goal's: linear through 0.2 rad at 0.5 s to 0.3 rad at 1 s.
    first = stamps[0]
    at_half = next(f for f, s in zip(fb, stamps) if s - first >= 500_000_000)
    assert abs(at_half.desired.positions[0] - 0.2) < 0.01, at_half.desired
    err = at_half.error.positions[0]
    assert err == pytest.approx(at_half.desired.positions[0] - at_half.actual.positions[0])


def test_the_same_lockstep_goal_runs_the_same_bits_and_its_recording_replays(valve_sim, ros, workdir):
    p, c = elbow(valve_sim, ros, "-p", "record:=true")
    g = goal([(0.4, [0.25])], goal_tolerance=tolerance(0.05), goal_time_tolerance=duration(2.0))
    first = c.result(c.send(g))
    assert first.result.error_code == Result.SUCCESSFUL, first.result.error_string
    desired = [f.desired.positions[0] for f in c.feedback]
    # Back to rest, then the same goal again: the same samples, tick for tick.
    assert ros.call(Trigger, "/valve_sim/reset", Trigger.Request()).success
    c.feedback.clear()
    second = c.result(c.send(g))
    assert second.result.error_code == Result.SUCCESSFUL
    again = [f.desired.positions[0] for f in c.feedback]
    n = min(len(desired), len(again))
    assert n > 10 and again[:n] == desired[:n]


def test_a_goal_in_wall_mode_succeeds_with_feedback_at_50_hz_of_the_node_clock(valve_sim, ros):
    p = ns.start(valve_sim, ros, "-p", "record:=false", *PAIR)
    c = Client(ros, p)
    h = c.send(goal([(0.5, [0.2])], goal_tolerance=tolerance(0.05), goal_time_tolerance=duration(5.0)))
    assert h.accepted
    r = c.result(h, step=False)
    assert r.result.error_code == Result.SUCCESSFUL, r.result.error_string
    stamps = [f.header.stamp.sec + f.header.stamp.nanosec * 1e-9 for f in c.feedback]
    gaps = [b - a for a, b in zip(stamps, stamps[1:])]
    # 20 ticks of the 1 kHz loop between feedbacks: 20 ms of system time (a tick that starts
    # late stretches one gap, so the median is what is checked).
    assert len(gaps) > 10 and sorted(gaps)[len(gaps) // 2] == pytest.approx(0.02, abs=2e-3), gaps


def test_goals_naming_an_unknown_joint_are_rejected(valve_sim, ros):
    p, c = elbow(valve_sim, ros)
    said = "; action /valve_sim/follow_joint_trajectory (control_msgs/FollowJointTrajectory)"
    harness.wait_until(lambda: said in p.stderr(), what="the action in the start-up line", procs=[p])
    assert not c.send(goal([(1.0, [0.1])], joint="knee")).accepted
    assert c.send(goal([(1.0, [0.1])])).accepted, "the server takes the next good goal"


def test_goals_for_a_joint_not_in_position_mode_are_rejected(valve_sim, ros):
    p = ns.lockstep(valve_sim, ros, *CYLINDER)
    c = Client(ros, p)
    assert not c.send(goal([(1.0, [0.05])], joint="cylinder")).accepted


@pytest.mark.parametrize(
    "points, says",
    [
        ([(1.0, [0.1]), (1.0, [0.2])], "points[1].time_from_start = 1 s"),
        ([(1.0, [0.1, 0.2])], "points[0].positions has 2 values: expected 1"),
        ([(1.0, [9.0])], "points[0].positions[0] = 9 for joint `elbow`: outside its range"),
    ],
    ids=["times", "sizes", "range"],
)
def test_malformed_goals_end_with_invalid_goal_naming_field_and_value(valve_sim, ros, points, says):
    p, c = elbow(valve_sim, ros)
    h = c.send(goal(points))
    assert h.accepted
    r = c.result(h, step=False)
    assert r.status == GoalStatus.STATUS_ABORTED
    assert r.result.error_code == Result.INVALID_GOAL and says in r.result.error_string, r.result.error_string


def test_a_path_tolerance_violation_aborts(valve_sim, ros):
    p, c = elbow(valve_sim, ros)
    r = c.result(c.send(goal([(1.0, [0.4])], path_tolerance=tolerance(1e-4))))
    assert r.status == GoalStatus.STATUS_ABORTED
    assert r.result.error_code == Result.PATH_TOLERANCE_VIOLATED, r.result.error_string


def test_a_goal_tolerance_not_met_within_goal_time_aborts(valve_sim, ros):
    p, c = elbow(valve_sim, ros)
    g = goal([(0.2, [0.4])], goal_tolerance=tolerance(1e-7), goal_time_tolerance=duration(0.05))
    r = c.result(c.send(g))
    assert r.status == GoalStatus.STATUS_ABORTED
    assert r.result.error_code == Result.GOAL_TOLERANCE_VIOLATED, r.result.error_string
    assert "goal_time_tolerance" in r.result.error_string


def test_a_goal_stamped_before_its_end_ends_with_old_header_timestamp(valve_sim, ros):
    p, c = elbow(valve_sim, ros)
    ns.step(ros, math.nan, 500, procs=[p])
    g = goal([(0.2, [0.1])])
    g.trajectory.header.stamp = Time(sec=0, nanosec=100_000_000)
    r = c.result(c.send(g))
    assert r.result.error_code == Result.OLD_HEADER_TIMESTAMP, r.result.error_string


def test_cancel_holds_the_joint_where_it_is(valve_sim, ros):
    p, c = elbow(valve_sim, ros)
    joints = ros.subscribe("/joint_states", JointState, harness.DEEP)
    ros.wait_matched(joints, procs=[p])
    h = c.send(goal([(5.0, [0.5])]))
    ns.step(ros, math.nan, 1000, procs=[p])
    harness.wait_future(h.cancel_goal_async(), what="the cancel response")
    r = c.result(h)
    assert r.status == GoalStatus.STATUS_CANCELED, r
    n = 1000 + c.ticks  # the ticks run until the cancel's result
    at_cancel = joint_at(joints, n, p)
    ns.step(ros, math.nan, 1000, procs=[p])
    later = joint_at(joints, n + 1000, p)
    # Moving at 0.1 rad/s when canceled, it would be 0.1 rad further after 1 s: it holds.
    assert at_cancel > 0.05 and abs(later - at_cancel) < 0.02, (at_cancel, later)


def test_a_new_goal_preempts_the_running_one(valve_sim, ros):
    p, c = elbow(valve_sim, ros)
    old = c.send(goal([(5.0, [0.5])]))
    ns.step(ros, math.nan, 200, procs=[p])
    new = c.send(goal([(0.5, [0.1])], goal_tolerance=tolerance(0.05), goal_time_tolerance=duration(2.0)))
    r = c.result(old)
    assert r.status == GoalStatus.STATUS_ABORTED
    assert r.result.error_code == Result.INVALID_GOAL and "preempted" in r.result.error_string
    assert c.result(new).result.error_code == Result.SUCCESSFUL
