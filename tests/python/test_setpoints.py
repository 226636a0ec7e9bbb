"""Closed-loop setpoints from a real rclpy peer against the real binary: a terminal whose
`regulator` valve is in `pressure` mode and whose cylinder joint `piston` is in `position`
mode (`piston.control:=position`). Pressure setpoints on `<valve>/pressure_setpoint` and
`pressure_setpoints`, joint targets on `joint_commands` (from a reliable depth-1 and a
best-effort publisher), voltage commands to a loop-driven valve refused, everything counted in
`/diagnostics`, recorded and replayed bit for bit; `joint_states` reaches a best-effort
(sensor-data) subscriber; `~/step` takes per-valve voltages, pressure setpoints and joint
targets, so that a controller run twice after a reset gives the same bits."""

from __future__ import annotations

import math
import signal
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64, Float64MultiArray
from std_srvs.srv import Trigger
from valve_sim_msgs.srv import Step

import harness
import node_support as ns

TERMINAL = [
    "-p", "valves:=[regulator, slide]", "-p", "regulator.chambers:=2", "-p", "slide.chambers:=2",
    "-p", "substeps:=10", "-p", "joints:=[piston]", "-p", "piston.actuator:=cylinder",
    "-p", "piston.valves:=[slide]", "-p", "piston.control:=position",
    "-p", "regulator.control:=pressure",
]  # fmt: skip

RELIABLE_1 = QoSProfile(
    depth=1,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)


def counts(diags: harness.Collector, part: str, want: dict[str, int], procs: Any) -> dict[str, str]:
    """Waits for a `/diagnostics` report whose `part` status has at least `want`'s counts."""

    def has(a: DiagnosticArray) -> bool:
        values = ns.diag_status(a, part)[2]
        return all(int(values[k]) >= v for k, v in want.items())

    return ns.diag_status(diags.wait_for(has, timeout=30, what=f"{part} {want}", procs=procs), part)[2]


def step_until_counted(ros: harness.RosPeer, diags: harness.Collector, publish: Any, part: str, want: dict[str, int], p: Any) -> None:
    """Publishes and advances one tick until `/diagnostics` counts `want` (a sample sent before
    the node's reader matched the publisher is lost)."""

    def once() -> bool:
        publish()
        ns.step(ros, math.nan, 1, procs=[p])
        values = ns.diag_status(diags.messages[-1], part)[2] if len(diags) else {}
        return bool(values) and all(int(values[k]) >= v for k, v in want.items())

    harness.wait_until(once, timeout=30, what=f"{part} {want}", interval=0.2, procs=[p])


def test_setpoint_topics_drive_the_loops_refuse_what_they_cannot_and_replay_bit_for_bit(valve_sim, ros, workdir):
    p = ns.lockstep(valve_sim, ros, *TERMINAL, "-p", "record:=true")
    diags = ros.subscribe("/diagnostics", DiagnosticArray)
    joints = ros.subscribe("/joint_states", JointState, harness.SENSOR_QOS)
    for col in (diags, joints):
        ros.wait_matched(col, procs=[p])
    targets_reliable = ros.publisher("/joint_commands", JointState, RELIABLE_1)
    targets_best_effort = ros.publisher("/joint_commands", JointState, harness.SENSOR_QOS)
    pressure = ros.publisher("/regulator/pressure_setpoint", Float64)
    pressures = ros.publisher("/pressure_setpoints", Float64MultiArray)
    volts = ros.publisher("/slide/command_voltage", Float64)
    for pub in (targets_reliable, targets_best_effort, pressure, pressures, volts):
        ros.wait_matched(pub, procs=[p])

    target = JointState(name=["piston"], position=[0.05])
    step_until_counted(ros, diags, lambda: targets_reliable.publish(target), "setpoints", {"targets_accepted": 1}, p)
    bad = JointState(name=["knee", "piston"], position=[0.0, math.nan])
    step_until_counted(ros, diags, lambda: targets_best_effort.publish(bad), "setpoints", {"targets_refused": 2}, p)
    step_until_counted(ros, diags, lambda: pressure.publish(Float64(data=3.0e5)), "setpoints", {"pressure_accepted": 1}, p)
    wrong = Float64MultiArray(data=[1.0])
    step_until_counted(ros, diags, lambda: pressures.publish(wrong), "setpoints", {"rejected_pressure_arrays": 1}, p)
    step_until_counted(ros, diags, lambda: volts.publish(Float64(data=9.0)), "commands", {"refused_loop_driven": 1}, p)
    # The held target and setpoint drive the joint and the chamber; the refused ones change
    # nothing (the NaN target did not replace 0.05 m, 9 V did not reach the slide's valve).
    # The burst's last state from the reply: a reader of `states` may lose samples of a burst.
    last = ns.step(ros, math.nan, 1500, procs=[p])
    assert abs(last.pressure_a - 3.0e5) < 0.2e5, last.pressure_a
    # A best-effort reader may lose samples of a burst: one more tick at a time until one
    # arrives from after it.
    def after_burst() -> Any:
        ns.step(ros, math.nan, 1, procs=[p])
        m = joints.messages[-1] if len(joints) else None
        return m if m is not None and m.header.stamp.sec >= last.header.stamp.sec else None

    final = harness.wait_until(after_burst, what="a joint state after the burst", interval=0.1, procs=[p])
    assert list(final.name) == ["piston"]
    assert abs(final.position[0] - 0.05) < 0.01, final.position
    values = counts(diags, "setpoints", {"targets_accepted": 1, "targets_refused": 2}, [p])
    assert set(values) >= {"pressure_accepted", "pressure_refused", "targets_accepted", "targets_refused"}, values

    p.stop_cleanly(signal.SIGTERM)
    file = harness.recording(workdir)
    topics = {t for t, *_rest in ns.decode_all(file)}
    assert "/valve_sim/setpoint_schedule" in topics, topics
    r = harness.replay(file)
    assert r.returncode == 0 and "identical" in r.stdout, r.stdout + r.stderr


class Controller:
    """A controller of the terminal that reads each `~/step` reply and sets the next step's
    inputs from it: a P law on the piston's position for its target's velocity feed-forward,
    the regulator's pressure setpoint swept with the piston."""

    def __init__(self) -> None:
        self.k = 0

    def request(self, reply: Any) -> Step.Request:
        self.k += 1
        x = reply.joint_positions[0] if reply is not None else 0.0
        goal = 0.02 + 0.06 * (self.k // 20 % 2)
        return Step.Request(
            command_voltage=math.nan,
            ticks=5,
            pressure_setpoints=[2.0e5 + 2.0e6 * x, math.nan],
            joint_names=["piston"],
            joint_positions=[goal],
            joint_velocities=[5.0 * (goal - x)],
        )


def run(ros: harness.RosPeer, p: Any, steps: int) -> list[tuple]:
    """The controller's run of `steps` steps: every reply's states (without their stamps) and
    joints, floats as bits."""
    c, reply, out = Controller(), None, []
    for _ in range(steps):
        reply = ros.call(Step, "/valve_sim/step", c.request(reply), procs=[p])
        assert reply.success, reply.message
        valves = tuple(ns.bits(s)[3:] for s in reply.states)
        joints = tuple(ns.float_bits(x) for x in (*reply.joint_positions, *reply.joint_velocities, *reply.joint_efforts))
        out.append((valves, tuple(reply.joint_names), joints))
    return out


def test_a_controller_run_twice_after_a_reset_through_step_gives_the_same_bits(valve_sim, ros):
    """The bug: a controller of a terminal had to publish its per-valve commands on topics and
    then call `~/step`; whether a command arrived before the step was a race, so the same
    controller gave other bits on another run. `~/step` now carries them."""
    p = ns.lockstep(valve_sim, ros, *TERMINAL, "-p", "record:=true")
    first = run(ros, p, 60)
    r = ros.call(Trigger, "/valve_sim/reset", Trigger.Request(), procs=[p])
    assert r.success, r.message
    second = run(ros, p, 60)
    assert first == second
    assert first[0][1] == ("piston",) and len(first[0][0]) == 2
    assert first[-1][2][0] != first[0][2][0]  # the piston moved


def test_step_refuses_a_bad_size_naming_the_field_and_both_sizes(valve_sim, ros):
    p = ns.lockstep(valve_sim, ros, *TERMINAL)
    bad = [
        (Step.Request(ticks=1, command_voltage=math.nan, command_voltages=[1.0]), "`command_voltages` has 1 values; expected 2"),
        (Step.Request(ticks=1, command_voltage=math.nan, joint_names=["piston"]), "`joint_positions` has 0 values; expected 1"),
        (Step.Request(ticks=1, command_voltage=math.nan, joint_names=["knee"], joint_positions=[0.0]), "`knee`"),
    ]
    for request, text in bad:
        r = ros.call(Step, "/valve_sim/step", request, procs=[p])
        assert not r.success and text in r.message, r.message
    ok = ros.call(Step, "/valve_sim/step", Step.Request(ticks=3, command_voltage=math.nan), procs=[p])
    assert ok.success and ok.states[1].tick == 3 and list(ok.joint_names) == ["piston"], ok
    assert ns.bits(ok.state) == ns.bits(ok.states[0])
