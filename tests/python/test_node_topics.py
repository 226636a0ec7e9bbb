"""Discovery, topics, rates and commands of the real node, seen by a real rclpy peer."""

from __future__ import annotations

import math
import os
import struct
import time
from pathlib import Path
from typing import Any

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Float64, String

import harness
import node_support as ns
from node_support import ValveState

DATA_TOPICS = {
    "spool_position": (Float64, "std_msgs/msg/Float64"),
    "mass_flow": (Float64, "std_msgs/msg/Float64"),
    "chamber_pressure": (FluidPressure, "sensor_msgs/msg/FluidPressure"),
    "state": (ValveState, "valve_sim_msgs/msg/ValveState"),
}


def test_discovery_names_namespace_topic_types_and_services(valve_sim, ros):
    p = ns.start(valve_sim, ros, "-p", "record:=false")
    for topic, (_, type_name) in DATA_TOPICS.items():
        ros.wait_for_topic(f"/{topic}", type_name, procs=[p])
    ros.wait_for_topic("/command_voltage", "std_msgs/msg/Float64", procs=[p])
    ros.wait_for_topic("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", procs=[p])
    services = dict(ros.node.get_service_names_and_types())
    harness.wait_until(lambda: "/valve_sim/reset" in dict(ros.node.get_service_names_and_types()), what="~/reset")
    services = dict(ros.node.get_service_names_and_types())
    assert services["/valve_sim/reset"] == ["std_srvs/srv/Trigger"]
    assert "/valve_sim/step" not in services  # lockstep only (test_newcomer.py)
    assert services["/valve_sim/set_parameters"] == ["rcl_interfaces/srv/SetParameters"]


def test_node_namespace_and_topic_remaps(valve_sim, ros):
    p = ns.start(
        valve_sim,
        ros,
        "-r", "__node:=flexor_valve",
        "-r", "__ns:=/arm/elbow",
        "-r", "state:=valve_state",
        "-r", "/arm/elbow/command_voltage:=/arm/cmd",
        "-p", "record:=false",
        name="flexor_valve",
        ns="/arm/elbow",
    )
    ros.wait_for_topic("/arm/elbow/valve_state", "valve_sim_msgs/msg/ValveState", procs=[p])
    ros.wait_for_topic("/arm/elbow/spool_position", "std_msgs/msg/Float64", procs=[p])
    ros.wait_for_topic("/arm/cmd", "std_msgs/msg/Float64", procs=[p])
    topics = ros.topics()
    assert "/state" not in topics and "/arm/elbow/state" not in topics and "/arm/elbow/command_voltage" not in topics
    harness.wait_until(
        lambda: "/arm/elbow/flexor_valve/reset" in dict(ros.node.get_service_names_and_types()), what="remapped ~/reset"
    )
    # The remapped command topic drives the valve.
    states = ros.subscribe("/arm/elbow/valve_state", ValveState)
    pub = ros.publisher("/arm/cmd", Float64)
    ros.wait_matched(pub, procs=[p])
    assert ns.command(pub, states, 7.0, procs=[p]).header.frame_id == "flexor_valve"


# Sensor-data QoS (best effort, volatile) with a deeper history than its usual 5: the depth is
# the subscriber's own buffer, not part of matching, and at 1 kHz a Python subscriber that
# stalls 5 ms on a loaded machine overwrites its own samples, which would test rclpy, not us.
SENSOR_QOS_DEEP = harness.QoSProfile(
    depth=100,
    history=harness.SENSOR_QOS.history,
    reliability=harness.SENSOR_QOS.reliability,
    durability=harness.SENSOR_QOS.durability,
)


@pytest.mark.parametrize("topic", list(DATA_TOPICS))
@pytest.mark.parametrize("qos", [harness.DEFAULT_QOS, SENSOR_QOS_DEEP], ids=["default_qos", "sensor_qos"])
def test_subscribers_receive_every_topic_at_rate_hz(valve_sim, ros, qos, topic):
    """Counts the messages received whose DDS source timestamps fall in a 5 s window, so the
    rate is the node's, and every loss between the node and the subscriber shows. One topic at
    a time: on a loaded machine the Python peer, not the node, is the bottleneck."""
    p = ns.start(valve_sim, ros, "-p", "record:=false")
    rate = ns.get_params(ros, ["rate_hz"])["rate_hz"]
    window = int(5e9)
    stamps: list[int] = []
    sub = ros.node.create_subscription(
        DATA_TOPICS[topic][0], f"/{topic}", lambda _m, info: stamps.append(info["source_timestamp"]), qos
    )
    harness.wait_until(lambda: stamps, what=f"a message on /{topic}", procs=[p])
    t0 = stamps[0]
    harness.wait_until(lambda: stamps[-1] > t0 + window, timeout=30, what=f"5 s of /{topic}", procs=[p])
    ros.node.destroy_subscription(sub)
    n = sum(1 for t in stamps if t < t0 + window)
    assert abs(n / 5.0 - rate) <= 0.05 * rate, f"{topic}: {n / 5.0:.1f} msg/s, expected {rate} ±5 %"


def test_diagnostics_arrive_at_1_hz(valve_sim, ros):
    p = ns.start(valve_sim, ros, "-p", "record:=false")
    got = ros.collect("/diagnostics", DiagnosticArray, 5.0, procs=[p])
    assert 5 <= len(got) <= 7, f"{len(got)} /diagnostics messages in 5 s"
    names = [s.name for s in got[-1].msg.status]
    assert names == [f"/valve_sim: {part}" for part in ("real-time loop", "commands", "watchdog", "recording")]


PM_QOS = Path("/dev/cpu_dma_latency")


def pm_qos_latency_us() -> int:
    """The kernel's current CPU wake-up latency target (the strictest request held), us."""
    return struct.unpack("i", PM_QOS.read_bytes()[:4])[0]


@pytest.mark.skipif(not os.access(PM_QOS, os.R_OK | os.W_OK), reason="needs root and /dev/cpu_dma_latency")
def test_wall_loop_leaves_pm_qos_alone_by_default_and_holds_the_request_only_when_asked(valve_sim, ros):
    before = pm_qos_latency_us()
    if before == 0:
        pytest.skip("something else holds a 0 us PM QoS request: the node's cannot be told apart")
    diags = ros.subscribe("/diagnostics", DiagnosticArray)
    # The default (-1) leaves the system alone, and /diagnostics says so.
    p = ns.start(valve_sim, ros, "-p", "record:=false")
    diags.wait_for_count(1, timeout=10, procs=[p])
    _, _, values = ns.diag_status(diags.messages[-1], "real-time loop")
    assert values["cpu_dma_latency_us"] == "not held" and pm_qos_latency_us() == before
    assert p.stop()[0] == 0
    # Opt-in: 0 holds the request while the node runs and releases it with the process.
    p = ns.start(valve_sim, ros, "-p", "record:=false", "-p", "cpu_dma_latency_us:=0")
    harness.wait_until(lambda: pm_qos_latency_us() == 0, what="the node's 0 us PM QoS request", procs=[p])
    n = len(diags.messages)
    diags.wait_for_count(n + 1, timeout=10, procs=[p])
    _, _, values = ns.diag_status(diags.messages[-1], "real-time loop")
    assert values["cpu_dma_latency_us"] == "0" and int(values["sched_fifo_priority"]) > 0
    assert p.stop()[0] == 0
    assert pm_qos_latency_us() == before  # released with the process


def test_state_decodes_and_agrees_with_the_other_topics(valve_sim, ros):
    p = ns.start(valve_sim, ros, "-p", "record:=false")
    deep = harness.QoSProfile(depth=1000)  # four 1 kHz streams into one Python peer: lose none
    cols = {t: ros.subscribe(f"/{t}", typ, deep) for t, (typ, _) in DATA_TOPICS.items()}
    pub = ros.publisher("/command_voltage", Float64)
    ros.wait_matched(pub, procs=[p])
    for c in cols.values():
        ros.wait_matched(c, procs=[p])
    applied = ns.command(pub, cols["state"], 8.0, procs=[p])
    # A stretch of 300 ticks while the spool and pressure move, on every topic.
    cols["state"].wait_for(lambda s: s.tick >= applied.tick + 300, procs=[p])
    for c in cols.values():
        c.wait_for_count(300, procs=[p])
    states = cols["state"].messages
    assert all(isinstance(s, ValveState) and ns.finite(s) for s in states)
    ticks = [s.tick for s in states]
    assert ticks == sorted(ticks) and len(set(ticks)) == len(ticks)
    by_stamp = {(s.header.stamp.sec, s.header.stamp.nanosec): s for s in states}
    matched = 0
    for fp in cols["chamber_pressure"].messages:
        s = by_stamp.get((fp.header.stamp.sec, fp.header.stamp.nanosec))
        if s is not None:
            matched += 1
            assert fp.fluid_pressure == s.pressure_a and fp.header.frame_id == s.header.frame_id == "valve_sim"
    assert matched > 100
    # Float64 topics carry no stamp: their values are the states' values, in the same order.
    for field in ("spool_position", "mass_flow"):
        values = [m.data for m in cols[field].messages]
        state_values = [getattr(s, field) for s in states]
        # Align at the first change of value (runs of equal values are ambiguous).
        k = next(i for i in range(1, len(state_values)) if state_values[i] != state_values[i - 1])
        start = values.index(state_values[k]) - k
        assert start >= 0, field
        n = min(len(values) - start, len(state_values))
        assert n > 100 and values[start : start + n] == state_values[:n], field
    assert any(s.spool_position > 0 for s in states) and states[-1].pressure_a > states[0].pressure_a


def _settled(ros, p, states, volts, pub, ticks=1000):
    """Publishes `volts` (20 Hz, like `ros2 topic pub -r 20`) until the node applies it, keeps
    it for `ticks` more of the node's ticks, returns the states of that stretch."""
    start = len(states)
    first = ns.command(pub, states, volts, procs=[p], start=start)

    def held() -> bool:
        pub.publish(Float64(data=volts))
        return states.messages[-1].tick >= first.tick + ticks

    harness.wait_until(held, what=f"{ticks} ticks at {volts} V", interval=0.05, procs=[p])
    return [s for s in states.messages[start:] if s.applied_voltage == volts]


@pytest.mark.parametrize("qos", [harness.DEFAULT_QOS, harness.SENSOR_QOS], ids=["reliable_publisher", "best_effort_publisher"])
def test_publishers_drive_the_valve_as_the_model_predicts(valve_sim, ros, qos):
    p = ns.start(valve_sim, ros, "-p", "record:=false")
    ref = ns.lockstep(valve_sim, ros, ns="/ref")
    states = ros.subscribe("/state", ValveState)
    pub = ros.publisher("/command_voltage", Float64, qos)
    ros.wait_matched(pub, procs=[p])
    states.wait_for_count(1, procs=[p])
    p0 = states.messages[-1].pressure_a
    supply, exhaust = states.messages[-1].supply_pressure, states.messages[-1].exhaust_pressure
    rate = int(ns.get_params(ros, ["rate_hz"])["rate_hz"])

    up = _settled(ros, p, states, 7.5, pub)
    x_ref = ns.step(ros, 7.5, rate, "/ref/valve_sim", procs=[ref])
    assert up[-1].pressure_a > p0 and up[-1].pressure_a <= supply
    assert up[-1].spool_position > 0
    assert up[-1].normalized_opening == pytest.approx(x_ref.normalized_opening, abs=0.02)
    peak_flow = max(abs(s.mass_flow) for s in up)

    down = _settled(ros, p, states, 2.5, pub)
    x_ref = ns.step(ros, 2.5, rate, "/ref/valve_sim", procs=[ref])
    assert down[-1].pressure_a < up[-1].pressure_a and down[-1].pressure_a >= exhaust
    assert down[-1].spool_position < 0
    assert down[-1].normalized_opening == pytest.approx(x_ref.normalized_opening, abs=0.02)

    centre = _settled(ros, p, states, 5.0, pub)
    assert abs(centre[-1].mass_flow) <= 0.02 * peak_flow, (centre[-1].mass_flow, peak_flow)
    assert abs(centre[-1].normalized_opening) <= 0.05


def test_bad_commands_never_produce_non_finite_output_and_are_counted(valve_sim, ros):
    p = ns.start(valve_sim, ros, "-p", "record:=false")
    states = ros.subscribe("/state", ValveState)
    diags = ros.subscribe("/diagnostics", DiagnosticArray)
    pub = ros.publisher("/command_voltage", Float64)
    ros.wait_matched(pub, procs=[p])
    states.wait_for_count(1, procs=[p])
    ns.command(pub, states, 7.0, procs=[p])
    bad = [math.nan, math.inf, -math.inf, -3.0, 1e9]
    for i, v in enumerate(bad):
        pub.publish(Float64(data=v))
        states.wait_for(lambda s, i=i: s.rejected_commands + s.clamped_commands >= i + 1, procs=[p])
    last = states.wait_for(lambda s: s.rejected_commands == 3 and s.clamped_commands == 2, procs=[p])
    assert last.applied_voltage == 10.0  # 1e9 V clamped to 10 V; NaN and inf held the setpoint
    states.wait_for(lambda s: s.tick >= last.tick + 200, procs=[p])  # 200 ticks after the last
    assert all(ns.finite(s) for s in states.messages)
    d = diags.wait_for(lambda a: ns.diag_status(a, "commands")[2].get("rejected") == "3", procs=[p])
    level, _, values = ns.diag_status(d, "commands")
    # ns.command() may have sent 7 V more than once before seeing it applied.
    assert values["clamped"] == "2" and int(values["received"]) >= len(bad) + 1
    _, _, loop = ns.diag_status(d, "real-time loop")
    assert loop["non_finite_outputs"] == "0"


def test_samples_of_another_type_are_counted_as_undecodable_and_change_nothing(valve_sim, ros, make_ros_peer):
    """A publisher of another type on command_voltage: DDS does not match a writer whose type
    name differs with the node's reader, and samples of another type written under the
    Float64 type name (here an Int32, 4 bytes where a Float64 has 8) reach the node, which
    counts them as `undecodable` in /diagnostics and applies nothing."""
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Int32

    p = ns.start(valve_sim, ros, "-p", "record:=false")
    states = ros.subscribe("/state", ValveState)
    diags = ros.subscribe("/diagnostics", DiagnosticArray)
    wrong = make_ros_peer("wrong_type").publisher("/command_voltage", String)
    ros.wait_matched(diags, procs=[p])
    # The graph has both: the node's Float64 reader and the String writer.
    harness.wait_until(
        lambda: set(ros.topics().get("/command_voltage", [])) == {"std_msgs/msg/Float64", "std_msgs/msg/String"},
        what="/command_voltage with both types in the graph",
        procs=[p],
    )
    disguised = ros.publisher("/command_voltage", Float64)
    ros.wait_matched(disguised, procs=[p])
    raw = serialize_message(Int32(data=7))

    def counted() -> Any:
        wrong.publish(String(data="7.5"))
        disguised.publish(raw)
        return next((a for a in diags.messages if int(ns.diag_status(a, "commands")[2]["undecodable"]) > 0), None)

    report = harness.wait_until(counted, what="`undecodable` above 0 in /diagnostics", interval=0.05, procs=[p])
    level, message, values = ns.diag_status(report, "commands")
    assert level == 1 and "undecodable" in message, (level, message)
    assert values["received"] == values["rejected"] == values["clamped"] == "0", values
    after = states.wait_for(lambda s: _stamp_ns(s) >= _stamp_ns(report), procs=[p])
    assert after.command_voltage == 5.0 and after.rejected_commands == 0 and after.clamped_commands == 0
    assert wrong.get_subscription_count() == 0, "a String writer matched the node's Float64 reader"
    right = ros.publisher("/command_voltage", Float64)
    ros.wait_matched(right, procs=[p])
    ns.command(right, states, 6.5, procs=[p])
    n = len(states)
    states.wait_for_count(n + 100, procs=[p])  # still ticking


def _stamp_ns(msg: Any) -> int:
    return msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec


def test_watchdog_trips_and_recovers_in_wall_mode(valve_sim, ros, workdir):
    p = ns.start(valve_sim, ros, "-p", "command_timeout:=0.2", "-p", "failsafe_voltage:=4.0")
    states = ros.subscribe("/state", ValveState)
    diags = ros.subscribe("/diagnostics", DiagnosticArray)
    pub = ros.publisher("/command_voltage", Float64)
    ros.wait_matched(pub, procs=[p])
    first = ns.command(pub, states, 7.5, procs=[p])
    tripped = states.wait_for(lambda s: s.applied_voltage == 4.0, procs=[p])
    rate = ns.get_params(ros, ["rate_hz"])["rate_hz"]
    # command() may have published more than once after `first`, so live this is a lower bound;
    # the exact count is taken from the recording below.
    assert tripped.tick - first.tick >= 0.2 * rate, f"tripped {tripped.tick - first.tick} ticks after 7.5 V"
    d = diags.wait_for(lambda a: ns.diag_status(a, "watchdog")[2]["tripped"] == "true", procs=[p])
    level, message, _ = ns.diag_status(d, "watchdog")
    assert level == 1 and "tripped" in message, (level, message)
    ns.command(pub, states, 6.0, procs=[p], start=len(states))
    # Keep commanding (the watchdog would trip again) until /diagnostics reports the recovery.
    n = len(diags)

    def recovered():
        pub.publish(Float64(data=6.0))
        return any(ns.diag_status(a, "watchdog")[2]["tripped"] == "false" for a in diags.messages[n:])

    harness.wait_until(recovered, what="/diagnostics to report the watchdog recovered", interval=0.05, procs=[p])
    assert states.messages[-1].applied_voltage == 6.0
    p.stop()
    # The node's own record of when it received each command and when the watchdog fired: the
    # fail-safe takes effect exactly command_timeout * rate_hz ticks after the last command.
    events = ns.recorded_schedule(workdir)
    trip = next(i for i, e in enumerate(events) if e.kind == 0 and e.origin == 2)
    last = max((e for e in events[:trip] if e.kind == 0 and e.origin == 0), key=lambda e: e.step)
    assert last.command_voltage == 7.5
    assert events[trip].step - last.step == round(0.2 * rate), (last.step, events[trip].step)
    assert events[trip].command_voltage == 4.0


def test_reset_service_returns_to_the_initial_state(valve_sim, ros):
    from std_srvs.srv import Trigger

    p = ns.start(valve_sim, ros, "-p", "record:=false")
    ref = ns.lockstep(valve_sim, ros, ns="/ref")
    initial = ns.step(ros, float("nan"), 1, "/ref/valve_sim", procs=[ref])  # tick 1 from the initial state
    states = ros.subscribe("/state", ValveState)
    pub = ros.publisher("/command_voltage", Float64)
    ros.wait_matched(pub, procs=[p])
    states.wait_for_count(1, procs=[p])
    ns.command(pub, states, 9.0, procs=[p])
    driven = states.wait_for(lambda s: s.pressure_a > initial.pressure_a + 0.5e5, procs=[p])
    r = ros.call(Trigger, "/valve_sim/reset", Trigger.Request(), procs=[p])
    assert r.success, r.message

    def boundary():
        got = states.messages
        return next((got[i] for i in range(1, len(got)) if got[i].tick < got[i - 1].tick), None)

    # The first state after the reset is tick 1 again (a reliable subscriber misses none).
    after = harness.wait_until(boundary, what="the tick counter to restart", procs=[p])
    assert after.tick == 1
    assert after.applied_voltage == 5.0
    for field in ns.STATE_FIELDS:
        assert getattr(after, field) == getattr(initial, field), field


def test_lockstep_serves_topics_and_clock_for_every_tick(valve_sim, ros):
    from rosgraph_msgs.msg import Clock

    p = ns.lockstep(valve_sim, ros)
    deep = harness.QoSProfile(depth=1000)  # a burst of ticks arrives within a millisecond
    states = ros.subscribe("/state", ValveState, deep)
    clock = ros.subscribe("/clock", Clock, deep)
    diags = ros.subscribe("/diagnostics", DiagnosticArray)
    ros.wait_matched(states, procs=[p])
    ros.wait_matched(clock, procs=[p])
    ros.wait_matched(diags, procs=[p])
    last = ns.step(ros, 7.0, 50, procs=[p])
    assert last.tick == 50 and last.applied_voltage == 7.0
    got = states.wait_for_count(50, procs=[p])
    assert [s.tick for s in got] == list(range(1, 51))
    assert ns.bits(got[-1]) == ns.bits(last)
    clocks = clock.wait_for_count(50, procs=[p])
    assert [(c.clock.sec, c.clock.nanosec) for c in clocks] == [(s.header.stamp.sec, s.header.stamp.nanosec) for s in got]
    rate = ns.get_params(ros, ["rate_hz"])["rate_hz"]
    assert last.header.stamp.sec * 1e9 + last.header.stamp.nanosec == pytest.approx(50 / rate * 1e9)
    # Lock-step must not advance by itself: the node's own once-a-second report shows a whole
    # second without a tick after the 50, and no state beyond them arrived.
    def idle(a) -> bool:
        loop = ns.diag_status(a, "real-time loop")[2]
        return loop["ticks"] == "50" and loop["ticks_last_second"] == "0"

    diags.wait_for(idle, timeout=10, what="a /diagnostics second without a tick after tick 50", procs=[p])
    assert [s.tick for s in states.messages] == list(range(1, 51)), "lock-step must not advance by itself"


def test_lockstep_step_replies_never_wait_for_a_heartbeat(valve_sim, ros):
    """300 `~/step` calls in lock-step, as a controller makes them (`ns.step`, the harness's
    one client per service): each reply takes milliseconds (0.7 s for 400 calls measured).
    With a client made per call, about one call in five took 3 s: the request written before
    the node's rustdds had matched the new writer was dropped and only resent at Fast DDS's
    next periodic HEARTBEAT (docs/upstream-rustdds-first-request.md). The bound, 1 s, is far
    from both. The first call may meet that race once; it is not timed."""
    p = ns.lockstep(valve_sim, ros)
    ns.step(ros, 5.0, 1, procs=[p])
    slow = []
    for k in range(300):
        t0 = time.monotonic()
        s = ns.step(ros, 5.0, 1, procs=[p])
        took = time.monotonic() - t0
        assert s.tick == k + 2
        if took > 1.0:
            slow.append((k, round(took, 3)))
    assert not slow, f"~/step calls slower than 1 s (call, s): {slow}"


def test_lockstep_runs_are_bit_identical(valve_sim, ros):
    a = ns.lockstep(valve_sim, ros, ns="/a")
    b = ns.lockstep(valve_sim, ros, ns="/b")
    sequence = [(7.5, 40), (math.nan, 25), (2.5, 60), (1e9, 5), (-3.0, 5), (math.inf, 3), (5.0, 100)]
    runs = []
    for node, proc in (("/a/valve_sim", a), ("/b/valve_sim", b)):
        runs.append([ns.bits(ns.step(ros, v, n, node, procs=[proc])) for v, n in sequence])
    assert runs[0] == runs[1]
    assert len(set(runs[0])) == len(sequence)


def test_sim_clock_mode_publishes_clock_and_stamps_in_sim_time(valve_sim, ros):
    from rosgraph_msgs.msg import Clock

    p = ns.start(valve_sim, ros, "-p", "record:=false", "-p", "clock_mode:=sim", "-p", "real_time_factor:=0.5")
    clock = ros.subscribe("/clock", Clock)
    states = ros.subscribe("/state", ValveState)
    diags = ros.subscribe("/diagnostics", DiagnosticArray)
    ros.wait_matched(clock, procs=[p])
    ros.wait_matched(diags, procs=[p])
    rate = ns.get_params(ros, ["rate_hz"])["rate_hz"]
    # The node's own once-a-second reports (on its wall clock): at real_time_factor 0.5 the
    # loop runs 0.5 * rate_hz ticks in each second, and the reports' stamps are simulated time,
    # ticks / rate_hz. The first report may cover a partial second: it is not counted.
    reports = diags.wait_for_count(4, procs=[p])[1:4]
    loop = [ns.diag_status(a, "real-time loop")[2] for a in reports]
    ticks = [int(v["ticks"]) for v in loop]
    per_second = (ticks[-1] - ticks[0]) / (len(ticks) - 1)
    assert per_second == pytest.approx(0.5 * rate, rel=0.1), (ticks, [v["ticks_last_second"] for v in loop])
    for a, n in zip(reports, ticks):
        stamp = a.header.stamp.sec + a.header.stamp.nanosec * 1e-9
        assert stamp == pytest.approx(n / rate, abs=5 / rate), (stamp, n)
    s = states.wait_for_count(1, procs=[p])[-1]
    assert s.header.stamp.sec < 1000  # simulated time since start, not the epoch
    stamps = [c.clock.sec * 10**9 + c.clock.nanosec for c in clock.wait_for_count(100, procs=[p])]
    assert stamps == sorted(stamps)
