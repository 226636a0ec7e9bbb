"""Recording to MCAP, read by third-party tools, and `valve_sim replay` on real node runs.

Each test runs the real node (it records to ./recordings by default, in the test's workdir),
then reads the file with the Python `mcap` reader + `mcap-ros2-support` (schemas from the file
only), with `rosbags`, and with `valve_sim replay`.
"""

from __future__ import annotations

import math
import signal
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

import harness
import node_support as ns
from harness import recording, replay, simulate
from node_support import ValveState, decode_all, decode_readable_part
from node_support import float_bits as bits


def same(a, b, fields) -> list[str]:
    """Fields whose values differ (floats compared bit for bit, NaN == NaN)."""
    bad = []
    for name in fields:
        x, y = getattr(a, name), getattr(b, name)
        if isinstance(x, float):
            if not (x == y or (math.isnan(x) and math.isnan(y))) or math.copysign(1, x) != math.copysign(1, y):
                bad.append(f"{name}: {x!r} != {y!r}")
        elif x != y:
            bad.append(f"{name}: {x!r} != {y!r}")
    return bad


def is_subsequence(short: list, long: list) -> bool:
    it = iter(long)
    return all(any(x == y for y in it) for x in short)


def send(ros, node_proc, states, values, topic="/command_voltage"):
    """Publish each setpoint until the node's published state shows it arrived (a new
    command_voltage, or a clamp / reject count that went up): discovery is asymmetric, so a
    matched publisher alone does not mean the node hears it yet. Returns (value, send time)
    of every publish."""
    pub = ros.publisher(topic, Float64)
    ros.wait_matched(pub, procs=[node_proc])
    sent = []
    for v in values:
        before = states.wait_for(procs=[node_proc]) if len(states) == 0 else states.messages[-1]
        start = len(states)

        def arrived(s, v=v, before=before):
            if math.isnan(v):
                return s.rejected_commands > before.rejected_commands
            if not 0.0 <= v <= 10.0:
                return s.clamped_commands > before.clamped_commands
            return s.command_voltage == v

        for _ in range(50):
            sent.append((v, time.time_ns()))
            pub.publish(Float64(data=v))
            try:
                states.wait_for(arrived, timeout=0.3, start=start, procs=[node_proc])
                break
            except harness.WaitTimeout:
                continue
        else:
            raise AssertionError(f"the node never applied {v}")
    return sent


def dedup(values: list[float]) -> list[float]:
    """Consecutive repeats removed (a command may have been published more than once)."""
    out: list[float] = []
    for v in values:
        if not out or not (v == out[-1] or (math.isnan(v) and math.isnan(out[-1]))):
            out.append(v)
    return out


def test_node_recording_decodes_with_its_own_schemas_and_equals_what_rclpy_received(valve_sim, ros, workdir):
    node = valve_sim()
    ros.wait_for_topic("/state", "valve_sim_msgs/msg/ValveState", procs=[node])
    states = ros.subscribe("/state", ValveState, harness.DEFAULT_QOS)
    spool = ros.subscribe("/spool_position", Float64, harness.DEFAULT_QOS)
    pressure = ros.subscribe("/chamber_pressure", FluidPressure, harness.DEFAULT_QOS)
    for col in (states, spool, pressure):
        ros.wait_matched(col, procs=[node])
    sent = send(ros, node, states, [7.5, 2.5, float("nan"), 12.0])
    states.wait_for_count(500, procs=[node])
    node.stop_cleanly()

    msgs = decode_all(recording(workdir))
    by_topic: dict[str, list] = {}
    for topic, schema, log_time, publish_time, seq, decoded in msgs:
        by_topic.setdefault(topic, []).append((schema, log_time, publish_time, seq, decoded))
    assert {t: by_topic[t][0][0] for t in by_topic} == {
        "/command_voltage": "std_msgs/msg/Float64",
        "/spool_position": "std_msgs/msg/Float64",
        "/mass_flow": "std_msgs/msg/Float64",
        "/chamber_pressure": "sensor_msgs/msg/FluidPressure",
        "/state": "valve_sim_msgs/msg/ValveState",
        "/valve_sim/replay_schedule": "valve_sim_msgs/msg/ScheduleEvent",
    }

    # Every state rclpy received is in the file, identical in every field.
    fields = list(ValveState.get_fields_and_field_types())
    recorded = {m[4].tick: m[4] for m in by_topic["/state"]}
    live = states.messages
    assert len(live) >= 500
    for s in live:
        r = recorded.get(s.tick)
        assert r is not None, f"tick {s.tick} received live but not recorded"
        assert r.header.stamp.sec == s.header.stamp.sec and r.header.stamp.nanosec == s.header.stamp.nanosec
        assert r.header.frame_id == s.header.frame_id
        diff = same(r, s, [f for f in fields if f != "header"])
        assert not diff, f"tick {s.tick}: {diff}"
    # log_time of an output = its stamp.
    for _schema, log_time, _pub, _seq, d in by_topic["/state"][:50]:
        assert log_time == d.header.stamp.sec * 10**9 + d.header.stamp.nanosec

    # The plain topics, in the order received, are in the recorded streams.
    rec_spool = [bits(m[4].data) for m in by_topic["/spool_position"]]
    assert is_subsequence([bits(m.data) for m in spool.messages], rec_spool)
    rec_p = {(m[4].header.stamp.sec, m[4].header.stamp.nanosec): m[4].fluid_pressure for m in by_topic["/chamber_pressure"]}
    for p in pressure.messages:
        assert bits(rec_p[(p.header.stamp.sec, p.header.stamp.nanosec)]) == bits(p.fluid_pressure)

    # The commands as received, NaN and out-of-range included: log time = receive time,
    # publish time = the sender's time (within the send window).
    cmds = by_topic["/command_voltage"]
    values = dedup([c[4].data for c in cmds])
    assert values[:2] == [7.5, 2.5] and math.isnan(values[2]) and values[3] == 12.0, values
    send_window = (sent[0][1], sent[-1][1] + 1_000_000_000)
    for _s, log_time, publish_time, _q, _d in cmds:
        assert publish_time <= log_time
        assert send_window[0] - 1_000_000 <= publish_time <= send_window[1], (publish_time, send_window)
        assert log_time - publish_time < 1_000_000_000
    sched = [m[4] for m in by_topic["/valve_sim/replay_schedule"]]
    assert dedup([e.command_voltage for e in sched if e.kind == 0])[:2] == [7.5, 2.5]

    r = replay(recording(workdir))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "identical" in r.stdout and "clock wall" in r.stdout


def test_rosbags_opens_the_recording_as_rosbag2_mcap_and_reads_every_topic(valve_sim, ros, workdir):
    from rosbags.highlevel import AnyReader
    from rosbags.rosbag2 import Reader

    node = valve_sim()
    ros.wait_for_topic("/state", procs=[node])
    states = ros.subscribe("/state", ValveState)
    sent = send(ros, node, states, [6.5])
    states.wait_for(lambda s: s.tick > 600, procs=[node])  # the file holds every tick up to it
    node.stop_cleanly(signal.SIGTERM)
    path = recording(workdir)

    with Reader(path) as bag:
        types = {c.topic: c.msgtype for c in bag.connections}
        assert types["/state"] == "valve_sim_msgs/msg/ValveState"
        assert types["/chamber_pressure"] == "sensor_msgs/msg/FluidPressure"
        for c in bag.connections:
            assert c.ext.serialization_format == "cdr"
            qos = c.ext.offered_qos_profiles
            assert len(qos) == 1 and qos[0].reliability.name == "RELIABLE", (c.topic, qos)
            assert qos[0].durability.name == "VOLATILE" and qos[0].history.name == "KEEP_LAST"
        counts = {c.topic: c.msgcount for c in bag.connections}
    assert counts["/state"] > 500 and 1 <= counts["/command_voltage"] <= len(sent)

    # Deserialize every message with the types rosbags builds from the in-file schemas alone.
    seen: dict[str, int] = {}
    with AnyReader([path]) as reader:
        for conn, _t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            seen[conn.topic] = seen.get(conn.topic, 0) + 1
            if conn.topic == "/state":
                assert msg.supply_pressure > msg.exhaust_pressure
    assert seen == {t: n for t, n in counts.items() if n}


def set_param(ros, node, name, value: float):
    req = SetParameters.Request(
        parameters=[Parameter(name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value))]
    )
    resp = ros.call(SetParameters, "/valve_sim/set_parameters", req, procs=[node])
    assert resp.results[0].successful, resp.results[0].reason


@pytest.mark.parametrize("mode", ["wall", "sim", "lockstep"])
def test_record_then_replay_is_bit_exact(valve_sim, ros, workdir, mode):
    args = ["--ros-args", "-p", f"clock_mode:={mode}"]
    if mode == "sim":
        args += ["-p", "real_time_factor:=3.0"]
    node = valve_sim(*args)
    if mode == "lockstep":
        Step = ns.Step
        for v, n in [(7.5, 150), (float("nan"), 50), (-3.0, 100), (2.5, 200)]:
            resp = ros.call(Step, "/valve_sim/step", Step.Request(command_voltage=v, ticks=n), procs=[node])
            assert resp.success, resp.message
        set_param(ros, node, "supply_pressure", 5.5e5)
        ros.call(Step, "/valve_sim/step", Step.Request(command_voltage=8.0, ticks=120), procs=[node])
        assert ros.call(Trigger, "/valve_sim/reset", Trigger.Request(), procs=[node]).success
        ros.call(Step, "/valve_sim/step", Step.Request(command_voltage=6.0, ticks=80), procs=[node])
    else:
        ros.wait_for_topic("/state", procs=[node])
        states = ros.subscribe("/state", ValveState)
        send(ros, node, states, [7.5, 1e9, 2.5])
        set_param(ros, node, "supply_pressure", 5.5e5)
        send(ros, node, states, [8.0])
        assert ros.call(Trigger, "/valve_sim/reset", Trigger.Request(), procs=[node]).success
        send(ros, node, states, [6.0])
    node.stop_cleanly(signal.SIGTERM)
    path = recording(workdir)
    r = replay(path)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"clock {mode}" in r.stdout and "1 resets" in r.stdout, r.stdout
    if mode == "lockstep":
        assert "700 steps" in r.stdout, r.stdout
    info = replay("--info", path)
    assert info.returncode == 0 and "supply_pressure" in info.stdout and "/state" in info.stdout


def test_simulate_record_then_replay_is_bit_exact(workdir):
    simulate(workdir, "--input", "sine:amplitude=4,freq=7", "--duration", "3", "--out", "out.csv")
    r = replay(recording(workdir))
    assert r.returncode == 0 and "3000 steps" in r.stdout, r.stdout + r.stderr


@pytest.mark.parametrize("signals", [["SIGTERM"], ["SIGINT", "SIGTERM"]], ids=["sigterm", "sigint-then-sigterm"])
def test_sigterm_mid_run_gives_an_indexed_complete_file(valve_sim, ros, workdir, signals):
    node = valve_sim()
    states = ros.subscribe("/state", ValveState)
    ros.wait_matched(states, procs=[node])
    # 1.5 s of the node's own simulated time: every topic has more than a thousand messages.
    states.wait_for(lambda s: s.tick >= 1500, procs=[node])
    # The second case is ros2 launch's escalation, with the SIGTERM arriving mid-shutdown (once
    # the node has said it is shutting down after the SIGINT).
    t0 = time.monotonic()
    for name in signals:
        node.send_signal(getattr(signal, name))
        if len(signals) > 1:
            harness.wait_until(
                lambda name=name: f"{name}: shutting down" in node.stderr() or not node.running(),
                timeout=5,
                what=f"`{name}: shutting down` on stderr",
                interval=0.002,
            )
    assert node.wait(5) == 0, node.log()
    assert time.monotonic() - t0 < 2.0
    path = recording(workdir)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None, "no summary: the file was not finalized"
        assert summary.statistics is not None and summary.chunk_indexes
        # Every chunk that holds messages is indexed (the first chunk holds only the schemas
        # and channels).
        with_messages = [ci for ci in summary.chunk_indexes if ci.message_end_time > 0]
        assert with_messages and all(ci.message_index_offsets for ci in with_messages)
        n = sum(1 for _ in reader.iter_messages(log_time_order=True))
        assert n == summary.statistics.message_count > 4 * 1000
        names = [m.name for m in reader.iter_metadata()]
    assert names == ["valve_sim", "valve_sim.final"]


@pytest.mark.unreplayable_recordings
def test_sigkill_mid_run_loses_at_most_about_a_second(valve_sim, ros, workdir):
    node = valve_sim()
    states = ros.subscribe("/state", ValveState, harness.DEFAULT_QOS)
    ros.wait_matched(states, procs=[node])
    states.wait_for_count(2500, timeout=30, procs=[node])
    last_live = states.messages[-1].tick
    node.send_signal(signal.SIGKILL)
    node.wait(5)
    path = recording(workdir)

    got, error = decode_readable_part(path)
    assert error is not None, "a killed recording cannot have a footer"
    ticks = [d.tick for t, _m, d in got if t == "/state"]
    assert ticks == list(range(1, len(ticks) + 1)), "the readable part has gaps"
    # At 1 kHz one second is 1000 ticks; chunks are closed every 0.5 s.
    assert ticks[-1] >= last_live - 1200, f"readable up to tick {ticks[-1]}, live saw {last_live}"

    r = replay(path)
    assert r.returncode == 2 and "truncated" in r.stderr, r.stderr
    r = replay("--allow-truncated", path)
    assert r.returncode == 0 and "not finalized" in r.stdout, r.stdout + r.stderr


def test_unwritable_record_dir_is_one_line_and_exit_2_and_record_false_writes_nothing(procs, ros, workdir):
    from diagnostic_msgs.msg import DiagnosticArray

    (workdir / "blocker").write_text("")
    node = procs.valve_sim("--ros-args", "-p", f"record_dir:={workdir / 'blocker' / 'sub'}")
    assert node.wait(20) == 2, node.log()
    err = node.stderr().strip().splitlines()
    assert len(err) == 1 and "cannot record to" in err[0], err

    node = procs.valve_sim("--ros-args", "-p", "record:=false")
    diags = ros.subscribe("/diagnostics", DiagnosticArray)
    ros.wait_matched(diags, procs=[node])
    # Two of the node's once-a-second reports: it has run for a second past its start-up
    # (where a recording would be opened), reporting that it does not record.
    reports = diags.wait_for_count(2, procs=[node])
    _level, _msg, rec = ns.diag_status(reports[-1], "recording")
    assert rec["record"] == "false", rec
    assert int(ns.diag_status(reports[-1], "real-time loop")[2]["ticks"]) > 0
    node.stop_cleanly()
    assert not (workdir / "recordings").exists()


def test_replay_publish_republishes_the_recorded_states_at_the_recorded_rate(procs, ros, workdir):
    simulate(workdir, "--input", "step:to=7.5,at=0.1", "--duration", "2", "--out", "out.csv")
    path = recording(workdir)
    recorded = {m[5].tick: m[5] for m in decode_all(path) if m[0] == "/state"}
    assert len(recorded) == 2000

    states = ros.subscribe("/state", ValveState)
    player = procs.start([harness.valve_sim_bin(), "replay", "--publish", "--rate", "2", "--loop", str(path)])
    ros.wait_matched(states, procs=[player])
    states.wait_for_count(1500, timeout=30, procs=[player])
    code, _took = player.stop(signal.SIGINT)
    assert code == 0, player.log()

    got = states.received
    fields = [f for f in ValveState.get_fields_and_field_types() if f != "header"]
    for r in got:
        want = recorded[r.msg.tick]
        assert (r.msg.header.stamp.sec, r.msg.header.stamp.nanosec) == (want.header.stamp.sec, want.header.stamp.nanosec)
        assert not same(want, r.msg, fields)
    # At --rate 2, 1000 recorded ticks per second become 2000 per second (+-25 %).
    run = [r for r in got[100:] if r.msg.tick > got[100].msg.tick][:1000]
    if len(run) == 1000:
        rate = 999 / ((run[-1].monotonic_ns - run[0].monotonic_ns) / 1e9)
        assert 1500 < rate < 2500, rate


@pytest.mark.unreplayable_recordings
def test_a_write_failure_while_running_reports_error_and_the_node_keeps_publishing(procs, ros, workdir):
    """The recording hits a file-size limit (RLIMIT_FSIZE, EFBIG: what a full disk looks like to
    the writer) after about a second: /diagnostics says ERROR, the node goes on publishing, and
    the file is readable up to the failure."""
    from diagnostic_msgs.msg import DiagnosticArray

    # `trap "" XFSZ`: an ignored signal stays ignored across exec, so the write fails (EFBIG)
    # instead of the kernel killing the process. `ulimit -f` counts KiB.
    cmd = ["bash", "-c", f'trap "" XFSZ; ulimit -f 200; exec "{harness.valve_sim_bin()}"']
    node = procs.start(cmd, name="valve_sim-limited")
    diags = ros.subscribe("/diagnostics", DiagnosticArray)
    ros.wait_matched(diags, procs=[node])

    def recording_error(arr) -> bool:
        return any(s.name.endswith(": recording") and s.level == b"\x02" for s in arr.status)

    bad = diags.wait_for(recording_error, timeout=30, procs=[node])
    msg = next(s.message for s in bad.status if s.name.endswith(": recording"))
    assert "write failed" in msg, msg

    states = ros.subscribe("/state", ValveState)
    ros.wait_matched(states, procs=[node])
    first = states.wait_for(procs=[node]).tick
    states.wait_for(lambda s: s.tick > first + 500, procs=[node])  # still simulating
    node.stop_cleanly(signal.SIGTERM)

    got, error = decode_readable_part(recording(workdir))
    assert error is not None
    ticks = [d.tick for t, _m, d in got if t == "/state"]
    assert len(ticks) > 200 and ticks == list(range(1, len(ticks) + 1))


def simulate_terminal(workdir: Path, valves: str, profile: str, duration: str) -> Path:
    """`valve_sim simulate --valves VALVES` recorded to terminal.mcap in workdir."""
    simulate(workdir, "--valves", valves, "--input", profile, "--duration", duration, "--out", "out.csv", "--mcap", "terminal.mcap")
    return workdir / "terminal.mcap"


def test_simulate_terminal_recording_reads_in_mcap_rosbags_and_rclpy(workdir):
    """`simulate --valves 3`: per-valve channels and `states` decode with the schemas in the
    file alone (mcap-ros2-support, rosbags) and with the rosidl-generated ValveStateArray."""
    from rclpy.serialization import deserialize_message
    from rosbags.highlevel import AnyReader
    from valve_sim_msgs.msg import ValveStateArray

    path = simulate_terminal(workdir, "3", "step:to=8,at=0.01", "0.3")
    got = decode_all(path)
    topics = {t: s for t, s, *_ in got}
    assert topics["/states"] == "valve_sim_msgs/msg/ValveStateArray"
    assert {f"/v{i}/state" for i in range(3)} <= set(topics)
    states = {seq: m for t, _s, _l, _p, seq, m in got if t == "/states"}
    per_valve = {(t, seq): m for t, _s, _l, _p, seq, m in got if t.endswith("/state") and t != "/states"}
    assert len(states) == 300
    for seq, arr in states.items():
        assert list(arr.names) == ["v0", "v1", "v2"] and len(arr.states) == 3
        for i, st in enumerate(arr.states):
            one = per_valve[(f"/v{i}/state", seq)]
            assert st.tick == one.tick == seq + 1
            assert bits(st.spool_position) == bits(one.spool_position)
    assert states[299].states[0].command_voltage == 8.0

    with open(path, "rb") as f:
        raw = [m.data for _s, c, m in make_reader(f).iter_messages(topics=["/states"])]
    typed = deserialize_message(raw[-1], ValveStateArray)
    assert list(typed.names) == ["v0", "v1", "v2"] and typed.states[2].tick == 300

    seen: dict[str, int] = {}
    with AnyReader([path]) as reader:
        types = {c.topic: c.msgtype for c in reader.connections}
        assert types["/command_voltages"] == "std_msgs/msg/Float64MultiArray"
        for conn, _t, data in reader.messages():
            msg = reader.deserialize(data, conn.msgtype)
            seen[conn.topic] = seen.get(conn.topic, 0) + 1
            if conn.topic == "/states":
                assert len(msg.states) == 3 and msg.states[1].supply_pressure > msg.states[1].exhaust_pressure
    assert seen["/states"] == 300 and seen["/v1/mass_flow"] == 300
    r = replay(path)
    assert r.returncode == 0 and "terminal of 3 valves" in r.stdout, r.stdout + r.stderr


def test_replay_publish_republishes_a_terminal_states_and_each_valve(procs, ros, workdir):
    """`replay --publish` of a `simulate --valves a,b` recording: `states` as recorded, and each
    valve's own `state` topic with that valve's values."""
    from valve_sim_msgs.msg import ValveStateArray

    path = simulate_terminal(workdir, "a,b", "step:to=7.5,at=0.1", "1")
    recorded = {m[5].states[0].tick: m[5] for m in decode_all(path) if m[0] == "/states"}
    assert len(recorded) == 1000

    arrays = ros.subscribe("/states", ValveStateArray)
    b_states = ros.subscribe("/b/state", ValveState)
    player = procs.start([harness.valve_sim_bin(), "replay", "--publish", "--loop", str(path)])
    ros.wait_matched(arrays, procs=[player])
    ros.wait_matched(b_states, procs=[player])
    arrays.wait_for_count(300, timeout=30, procs=[player])
    b_states.wait_for_count(300, timeout=30, procs=[player])
    code, _took = player.stop(signal.SIGINT)
    assert code == 0, player.log()

    fields = [f for f in ValveState.get_fields_and_field_types() if f != "header"]
    for r in arrays.received:
        want = recorded[r.msg.states[0].tick]
        assert list(r.msg.names) == ["a", "b"]
        assert not same(want.states[1], r.msg.states[1], fields)
    for r in b_states.received:
        assert not same(recorded[r.msg.tick].states[1], r.msg, fields)


def test_simulate_joints_recording_reads_in_mcap_and_rosbags_as_the_csv_has_them(workdir):
    """`simulate --terminal` with a muscle pair: `joint_states` (sensor_msgs/msg/JointState)
    decodes with the schema in the file (mcap-ros2-support) and in rosbags, one entry `elbow`
    per tick, with the bits of the CSV's joint columns on the pair's valves' rows."""
    from rosbags.highlevel import AnyReader

    (workdir / "arm.yaml").write_text(
        "valves:\n"
        "  - {name: flexor, input: 'step:to=8,at=0.01', params: {chambers: 1, substeps: 10}}\n"
        "  - {name: extensor, input: 'step:to=2,at=0.01', params: {chambers: 1, substeps: 10}}\n"
        "joints:\n"
        "  - {name: elbow, actuator: muscle_pair, valves: [flexor, extensor]}\n"
    )
    simulate(workdir, "--terminal", "arm.yaml", "--duration", "0.3", "--out", "arm.csv", "--mcap", "arm.mcap")
    path = workdir / "arm.mcap"
    lines = (workdir / "arm.csv").read_text().splitlines()
    header = lines[0].split(",")
    at = [header.index(c) for c in ("joint_position_rad", "joint_velocity_rad_per_s", "joint_effort_n_m")]
    flexor_rows = [row.split(",") for row in lines[1::2]]
    csv = [tuple(float(r[i]) for i in at) for r in flexor_rows]
    assert len(csv) == 300

    joints = [(seq, m) for t, s, _l, _p, seq, m in decode_all(path) if t == "/joint_states"]
    assert {s for t, s, *_ in decode_all(path) if t == "/joint_states"} == {"sensor_msgs/msg/JointState"}
    assert len(joints) == 300
    for seq, m in joints:
        assert list(m.name) == ["elbow"] and m.header.frame_id == "valve_sim"
        got = (m.position[0], m.velocity[0], m.effort[0])
        assert [bits(x) for x in got] == [bits(x) for x in csv[seq]], seq
    assert csv[-1][0] > 0.05  # flexor filled: the joint turned positive

    with AnyReader([path]) as reader:
        conns = [c for c in reader.connections if c.topic == "/joint_states"]
        assert [c.msgtype for c in conns] == ["sensor_msgs/msg/JointState"]
        last = None
        for conn, _t, data in reader.messages(connections=conns):
            last = reader.deserialize(data, conn.msgtype)
    assert bits(last.position[0]) == bits(csv[-1][0])
    r = replay(path)
    assert r.returncode == 0 and "identical" in r.stdout, r.stdout + r.stderr
