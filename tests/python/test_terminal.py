"""A valve terminal: one node serving four valves, seen by a real rclpy peer.

Numbers come from lock-step runs (each `~/step` advances the whole terminal; `states` is
published for every tick without dropping), so nothing here depends on wall-clock luck."""

from __future__ import annotations

import math
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import ListParameters
from std_msgs.msg import Float64, Float64MultiArray
from valve_sim_msgs.msg import ValveStateArray

import harness
import node_support as ns

VALVES = ["a", "b", "c", "d"]
DEEP = harness.DEEP
VALVES_ARG = f"valves:=[{', '.join(VALVES)}]"


def terminal(valve_sim: Any, ros: harness.RosPeer, *args: str) -> Any:
    """A 4-valve lock-step terminal, discovered, with its ~/step service up."""
    return ns.lockstep(valve_sim, ros, "-p", VALVES_ARG, *args)


def latest(col: Any) -> ValveStateArray:
    return col.messages[-1]


def test_terminal_topics_and_each_valve_answers_only_its_own_command(valve_sim, ros):
    p = terminal(valve_sim, ros)
    for v in VALVES:
        ros.wait_for_topic(f"/{v}/state", "valve_sim_msgs/msg/ValveState", procs=[p])
        ros.wait_for_topic(f"/{v}/command_voltage", "std_msgs/msg/Float64", procs=[p])
    ros.wait_for_topic("/states", "valve_sim_msgs/msg/ValveStateArray", procs=[p])
    ros.wait_for_topic("/command_voltages", "std_msgs/msg/Float64MultiArray", procs=[p])
    topics = ros.topics()
    assert "/state" not in topics and "/command_voltage" not in topics
    col = ros.subscribe("/states", ValveStateArray, DEEP)
    ros.wait_matched(col, procs=[p])
    first = ns.step(ros, math.nan, 1, procs=[p])
    s = col.wait_for(lambda m: True, procs=[p])
    assert list(s.names) == VALVES and len(s.states) == 4
    assert s.header.frame_id == "valve_sim" and first.tick == 1
    # One valve's command moves that valve only.
    pub = ros.publisher("/b/command_voltage", Float64)
    s = ns.step_until(ros, col, lambda: pub.publish(Float64(data=7.5)), lambda m: ns.applied(m)[1] == 7.5, p)
    assert ns.applied(s) == [5.0, 7.5, 5.0, 5.0]
    pub_d = ros.publisher("/d/command_voltage", Float64)
    s = ns.step_until(ros, col, lambda: pub_d.publish(Float64(data=2.5)), lambda m: ns.applied(m)[3] == 2.5, p)
    assert ns.applied(s) == [5.0, 7.5, 5.0, 2.5]
    # The valves' own topics carry their own state (every tick in lock-step at the default
    # per_valve_rate_hz 10: every 100th tick).
    b = ros.subscribe("/b/state", ns.ValveState, DEEP)
    ros.wait_matched(b, procs=[p])
    ns.step(ros, math.nan, 200, procs=[p])
    got = b.wait_for_count(1, procs=[p])
    assert all(m.applied_voltage == 7.5 and m.tick % 100 == 0 for m in got), [m.tick for m in got]


def test_command_voltages_drive_all_nan_keeps_one_and_wrong_lengths_are_rejected_and_counted(valve_sim, ros):
    p = terminal(valve_sim, ros)
    col = ros.subscribe("/states", ValveStateArray, DEEP)
    ros.wait_matched(col, procs=[p])
    pub = ros.publisher("/command_voltages", Float64MultiArray)
    target = [6.0, 7.0, 8.0, 9.0]
    s = ns.step_until(ros, col, lambda: pub.publish(Float64MultiArray(data=target)), lambda m: ns.applied(m) == target, p)
    keep = [1.0, math.nan, 2.0, 3.0]
    s = ns.step_until(ros, col, lambda: pub.publish(Float64MultiArray(data=keep)), lambda m: ns.applied(m)[0] == 1.0, p)
    assert ns.applied(s) == [1.0, 7.0, 2.0, 3.0]
    diag = ros.subscribe("/diagnostics", DiagnosticArray)
    for _ in range(3):
        pub.publish(Float64MultiArray(data=[4.0, 4.0]))
    pub.publish(Float64MultiArray(data=[4.0] * 5))

    def counted() -> Any:
        if not diag.messages:
            return None
        _, _, values = ns.diag_status(diag.messages[-1], "commands")
        return values if int(values["rejected_arrays"]) >= 1 else None

    values = harness.wait_until(counted, what="rejected arrays in /diagnostics", procs=[p])
    assert int(values["arrays"]) >= 2
    ns.step(ros, math.nan, 1, procs=[p])
    col.wait_for(lambda m: True, start=len(col) - 1, procs=[p])
    assert ns.applied(latest(col)) == [1.0, 7.0, 2.0, 3.0], "a wrong-length array changes nothing"


def test_per_valve_parameters_through_the_parameter_services(valve_sim, ros):
    p = terminal(valve_sim, ros, "-p", "b.preset:=mpye_5_m5", "-p", "c.supply_pressure:=500000.0")
    # By prefix, as `ros2 param list` with a prefix: the whole list of a terminal is larger than
    # one datagram (README, Known limitations: rustdds DATA_FRAG and Fast DDS).
    req = ListParameters.Request(prefixes=["b"], depth=0)
    b = list(ros.call(ListParameters, "/valve_sim/list_parameters", req, procs=[p]).result.names)
    assert "b.supply_pressure" in b and "b.preset" in b and "b.command_timeout" in b
    assert "b.rate_hz" not in b and all(n.startswith("b.") for n in b)
    values = ns.get_params(ros, ["valves", "b.preset", "a.preset", "c.supply_pressure", "rate_hz"])
    assert values["valves"] == VALVES and values["b.preset"] == "mpye_5_m5"
    assert values["a.preset"] == "mpye_5_1_8_hf" and values["c.supply_pressure"] == 5e5
    assert values["rate_hz"] == 1000.0
    d = ns.describe(ros, ["b.supply_pressure", "valves", "b.flow_model", "supply_pressure"])
    assert d["b.supply_pressure"].name == "b.supply_pressure" and "Pa" in d["b.supply_pressure"].description
    assert d["valves"].type == ParameterType.PARAMETER_STRING_ARRAY and d["valves"].read_only
    assert d["b.flow_model"].read_only
    assert d["supply_pressure"].type == ParameterType.PARAMETER_NOT_SET  # prefixed only
    (r,) = ns.set_params(ros, {"d.supply_pressure": -1.0})
    assert not r.successful and "d.supply_pressure" in r.reason, r.reason
    (r,) = ns.set_params(ros, {"b.flow_model": "simple"})
    assert not r.successful and "read-only" in r.reason
    r = ns.set_atomically(ros, {"a.supply_pressure": 6e5, "d.supply_pressure": 2e7})
    assert not r.successful and "d.supply_pressure" in r.reason
    assert ns.get_params(ros, ["a.supply_pressure"])["a.supply_pressure"] != 6e5
    (r,) = ns.set_params(ros, {"d.supply_pressure": 600000})
    assert r.successful, r.reason
    col = ros.subscribe("/states", ValveStateArray, DEEP)
    ros.wait_matched(col, procs=[p])
    ns.step(ros, math.nan, 1, procs=[p])
    s = col.wait_for(lambda m: True, procs=[p])
    supply = [x.supply_pressure for x in s.states]
    assert supply[3] == 6e5 and supply[2] == 5e5 and supply[0] == supply[1] != 6e5


def test_reset_and_lockstep_step_drive_the_whole_terminal(valve_sim, ros):
    p = terminal(valve_sim, ros)
    col = ros.subscribe("/states", ValveStateArray, DEEP)
    ros.wait_matched(col, procs=[p])
    first = ns.step(ros, 7.5, 10, procs=[p])
    got = col.wait_for_count(10, procs=[p])
    assert [m.states[0].tick for m in got] == list(range(1, 11))
    assert ns.applied(got[-1]) == [7.5] * 4, "a step's setpoint goes to every valve"
    assert ns.bits(first) == ns.bits(got[-1].states[0]), "the reply is the first valve's state"
    from std_srvs.srv import Trigger

    r = ros.call(Trigger, "/valve_sim/reset", Trigger.Request(), procs=[p])
    assert r.success, r.message
    after = ns.step(ros, math.nan, 1, procs=[p])
    s = col.wait_for(lambda m: m.states[0].tick == 1, start=10, procs=[p])
    assert after.tick == 1 and ns.applied(s) == [5.0] * 4, "every valve back to its initial state"


def test_each_valve_has_its_own_watchdog(valve_sim, ros):
    # c: 10 ms (10 ticks at 1 kHz) to 2 V; the others off.
    p = terminal(valve_sim, ros, "-p", "c.command_timeout:=0.01", "-p", "c.failsafe_voltage:=2.0")
    col = ros.subscribe("/states", ValveStateArray, DEEP)
    ros.wait_matched(col, procs=[p])
    ns.step(ros, 7.5, 1, procs=[p])  # arms every watchdog: a step's setpoint is a command
    ns.step(ros, math.nan, 20, procs=[p])
    got = col.wait_for_count(21, procs=[p])
    by_tick = {m.states[0].tick: ns.applied(m) for m in got}
    # The command took effect at tick 1; after 10 ticks without one the watchdog applies the
    # fail-safe at tick 11 (the core's rule, src/node/rt/core/tests.rs).
    assert by_tick[10] == [7.5] * 4
    assert by_tick[11] == [7.5, 7.5, 2.0, 7.5], by_tick
    assert by_tick[21] == [7.5, 7.5, 2.0, 7.5]
    diag = ros.subscribe("/diagnostics", DiagnosticArray)

    def tripped() -> Any:
        if not diag.messages:
            return None
        level, message, values = ns.diag_status(diag.messages[-1], "c")
        return (level, message, values) if values["tripped"] == "true" else None

    level, message, values = harness.wait_until(tripped, what="valve c tripped in /diagnostics", procs=[p])
    assert level == 1 and "2 V" in message and values["trips"] == "1"
    statuses = {s.name: s for s in diag.messages[-1].status}
    assert statuses["/valve_sim: c"].hardware_id == "c"
    assert ns.diag_status(diag.messages[-1], "a")[2]["tripped"] == "false"


def test_a_terminal_run_records_and_replays_bit_for_bit(valve_sim, ros, workdir):
    """Commands on several valves (an array, a valve's own topic, a refused array, a watchdog
    trip), a parameter change on one valve and a reset: `valve_sim replay` re-simulates the
    whole terminal and reproduces every recorded output bit for bit."""
    import signal

    from std_srvs.srv import Trigger

    p = terminal(valve_sim, ros, "-p", "record:=true", "-p", "c.command_timeout:=0.02")
    col = ros.subscribe("/states", ValveStateArray, DEEP)
    ros.wait_matched(col, procs=[p])
    arrays = ros.publisher("/command_voltages", Float64MultiArray)
    target = [6.0, 7.0, 8.0, 9.0]
    ns.step_until(ros, col, lambda: arrays.publish(Float64MultiArray(data=target)), lambda m: ns.applied(m) == target, p)
    b = ros.publisher("/b/command_voltage", Float64)
    ns.step_until(ros, col, lambda: b.publish(Float64(data=2.5)), lambda m: ns.applied(m)[1] == 2.5, p)
    arrays.publish(Float64MultiArray(data=[1.0]))
    ns.step(ros, math.nan, 50, procs=[p])  # c's watchdog trips
    (r,) = ns.set_params(ros, {"d.supply_pressure": 5.5e5})
    assert r.successful, r.reason
    ns.step(ros, 8.0, 30, procs=[p])
    assert ros.call(Trigger, "/valve_sim/reset", Trigger.Request(), procs=[p]).success
    ns.step(ros, math.nan, 20, procs=[p])
    p.stop_cleanly(signal.SIGTERM)
    path = harness.recording(workdir)
    r = harness.replay(path)
    assert r.returncode == 0 and "identical" in r.stdout, r.stdout + r.stderr
    assert "terminal of 4 valves" in r.stdout and "1 resets" in r.stdout, r.stdout
    assert "1 parameter changes" in r.stdout, r.stdout
    info = harness.replay("--info", path)
    assert info.returncode == 0, info.stderr
    for topic in ["/states", "/command_voltages", "/b/command_voltage", "/d/state"]:
        assert topic in info.stdout, (topic, info.stdout)
