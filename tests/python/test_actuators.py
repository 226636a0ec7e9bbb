"""Actuators from a real rclpy peer against the real binary: a DSNU-25 cylinder
under a PI position controller written here, and an antagonistic muscle pair, both on
`joint_states` (sensor_msgs/JointState).

Every number comes from lock-step runs: the controller (200 Hz) reads the joint after each
`~/step` of 5 ticks and sets the next 5 ticks' command with it, so the closed loop is
deterministic (the same run gives the same bits) and nothing depends on wall-clock luck."""

from __future__ import annotations

import math
from typing import Any

from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray
from valve_sim_msgs.msg import ValveStateArray


import harness
import node_support as ns

CYLINDER = ["-p", "actuator:=cylinder", "-p", "chambers:=2", "-p", "substeps:=10"]
TARGET = 0.05  # m
TOLERANCE = 1e-3  # m
LOAD = 100.0  # N against extension, set at LOAD_AT
LOAD_AT = 1200  # ticks (1 kHz)
TICKS = 2000
EVERY = 5  # ticks per control period


class PositionPi:
    """PI on the position error plus two standard additions of pneumatic servo practice: a
    light velocity damping term and a smooth compensation of the valve's centre dead band
    (the spool overlap); output around the 5 V centre, clamped to 0..10 V. Tuned on the model
    (1 kHz, default valve, DSNU-25, 200 Hz control): settles within 1 mm in 0.38 s, holds
    within 0.6 mm under +-100 N (without the dead-band term or with the integral alone it
    hunts through the seals' stick-slip by more than 1 mm)."""

    KP = 40.0  # V/m
    KI = 10.0  # V/(m s)
    KD = 0.5  # V/(m/s)
    DEAD_BAND = 0.2  # V
    SMOOTH = 0.05  # V

    def __init__(self, target: float, dt: float) -> None:
        self.target, self.dt, self.integral = target, dt, 0.0

    def command(self, position: float, velocity: float) -> float:
        e = self.target - position
        self.integral += e * self.dt
        c = self.KP * e + self.KI * self.integral - self.KD * velocity
        return min(10.0, max(0.0, 5.0 + self.DEAD_BAND * math.tanh(c / self.SMOOTH) + c))


def joint_states(ros: harness.RosPeer, p: Any, topic: str = "/joint_states") -> Any:
    ros.wait_for_topic(topic, "sensor_msgs/msg/JointState", procs=[p])
    col = ros.subscribe(topic, JointState, harness.DEEP)
    ros.wait_matched(col, procs=[p])
    return col


def test_a_pi_controller_drives_the_cylinder_to_50_mm_and_holds_it_under_a_step_load(valve_sim, ros):
    p = ns.lockstep(valve_sim, ros, *CYLINDER)
    col = joint_states(ros, p)
    pi = PositionPi(TARGET, EVERY * 1e-3)
    position, velocity = 0.0, 0.0
    for k in range(0, TICKS, EVERY):
        if k == LOAD_AT:
            (r,) = ns.set_params(ros, {"load_force": LOAD})
            assert r.successful, r.reason
        ns.step(ros, pi.command(position, velocity), EVERY, procs=[p])
        m = col.wait_for_count(k + EVERY, procs=[p])[k + EVERY - 1]
        position, velocity = m.position[0], m.velocity[0]
    trace = [(m, m.position[0]) for m in col.messages[:TICKS]]
    # Names and units: one joint `cylinder`, position in m inside the 100 mm stroke, every tick.
    first, last = trace[0][0], trace[-1][0]
    assert list(first.name) == ["cylinder"] and len(first.position) == len(first.effort) == 1
    assert all(0.0 <= x <= 0.1 for _, x in trace)
    assert first.header.frame_id == "valve_sim" and last.header.stamp.sec == 2 and last.header.stamp.nanosec == 0
    err = [abs(x - TARGET) for _, x in trace]
    # Within 1 mm from 1 s of simulated time until the load, and again 0.5 s after it.
    assert max(err[999:LOAD_AT]) < TOLERANCE, max(err[999:LOAD_AT])
    assert max(err[LOAD_AT + 500 :]) < TOLERANCE, max(err[LOAD_AT + 500 :])
    # The load moved it (it took the step) and the pressures' net force now carries it: the
    # effort is in N, the 100 N load within the seals' friction (Coulomb 12 N, breakaway 18 N).
    assert max(err[LOAD_AT : LOAD_AT + 500]) > 1e-5
    assert abs(last.effort[0] - LOAD) < 20.0, last.effort[0]
    assert abs(trace[LOAD_AT - 1][0].effort[0]) < 20.0
    d = ns.describe(ros, ["load_force", "bore", "actuator", "joint"])
    assert not d["load_force"].read_only and "N" in d["load_force"].description
    assert d["bore"].read_only and d["actuator"].read_only
    values = ns.get_params(ros, ["actuator", "joint", "bore", "load_force"])
    assert values == {"actuator": "cylinder", "joint": "cylinder", "bore": 0.025, "load_force": LOAD}
    (r,) = ns.set_params(ros, {"load_force": 1e9})
    assert not r.successful and "load_force" in r.reason and "1000000000" in r.reason, r.reason


PAIR = [
    "-p", "valves:=[flexor, extensor]", "-p", "flexor.chambers:=1", "-p", "extensor.chambers:=1",
    "-p", "substeps:=10", "-p", "joints:=[elbow]", "-p", "elbow.actuator:=muscle_pair",
    "-p", "elbow.valves:=[flexor, extensor]",
]  # fmt: skip


def test_the_muscle_pair_moves_its_joint_both_ways_when_the_commands_swap(valve_sim, ros):
    p = ns.lockstep(valve_sim, ros, *PAIR)
    joints = joint_states(ros, p)
    states = ros.subscribe("/states", ValveStateArray, harness.DEEP)
    ros.wait_matched(states, procs=[p])
    pub = ros.publisher("/command_voltages", Float64MultiArray)

    def swing(flexor: float, extensor: float) -> JointState:
        want = [flexor, extensor]
        ns.step_until(ros, states, lambda: pub.publish(Float64MultiArray(data=want)), lambda m: ns.applied(m) == want, p)
        n = len(joints)
        ns.step(ros, math.nan, 500, procs=[p])
        return joints.wait_for_count(n + 500, procs=[p])[-1]

    flexed = swing(8.0, 2.0)
    extended = swing(2.0, 8.0)
    assert list(flexed.name) == ["elbow"]
    # rad: a joint on a 20 mm pulley with 25 % contraction of a 200 mm muscle swings well under
    # +-2.5 rad; the flexor pulls it positive, the extensor negative.
    assert 0.1 < flexed.position[0] < 2.5, flexed.position
    assert -2.5 < extended.position[0] < -0.1, extended.position
    values = ns.get_params(ros, ["joints", "elbow.actuator", "elbow.valves", "elbow.pulley_radius"])
    assert values["joints"] == ["elbow"] and values["elbow.valves"] == ["flexor", "extensor"]
    assert values["elbow.actuator"] == "muscle_pair" and values["elbow.pulley_radius"] == 0.02
    # Every joint parameter is described with the range a set outside it is refused by.
    d = ns.describe(ros, ["elbow.load_torque", "elbow.pulley_radius"])
    ranges = {n: [(r.from_value, r.to_value) for r in x.floating_point_range] for n, x in d.items()}
    assert ranges == {"elbow.load_torque": [(-1e5, 1e5)], "elbow.pulley_radius": [(1e-3, 1.0)]}, ranges
    assert "range [-100000, 100000]" in d["elbow.load_torque"].description
    (r,) = ns.set_params(ros, {"elbow.load_torque": 2e5})
    assert not r.successful and "allowed [-100000, 100000]" in r.reason, r.reason


def test_an_actuated_recording_has_joint_states_and_replays_bit_for_bit(valve_sim, ros, procs, workdir):
    """A lock-step cylinder run with a load changed at run time: the recording's
    `joint_states` decodes with the schemas in the file alone (mcap-ros2-support, rosbags) and
    equals, bit for bit, what rclpy received on /joint_states; `valve_sim replay` re-simulates
    it identically (exit 0), `--info` lists the joint and `--publish` republishes
    `joint_states` as recorded."""
    import signal

    from rosbags.highlevel import AnyReader

    p = ns.lockstep(valve_sim, ros, *CYLINDER, "-p", "record:=true", "-p", "joint:=z_axis")
    joints = joint_states(ros, p)
    ns.step(ros, 8.0, 40, procs=[p])
    (r,) = ns.set_params(ros, {"load_force": 150.0})
    assert r.successful, r.reason
    ns.step(ros, 8.0, 40, procs=[p])
    ns.step(ros, 2.0, 40, procs=[p])
    received = joints.wait_for_count(120, procs=[p])
    p.stop_cleanly(signal.SIGTERM)
    file = harness.recording(workdir)

    got = [(seq, m) for t, schema, _l, _p, seq, m in ns.decode_all(file) if t == "/joint_states"]
    assert len(got) == 120 and {m.name[0] for _s, m in got} == {"z_axis"}
    live = {(m.header.stamp.sec, m.header.stamp.nanosec): m for m in received}
    for seq, m in got:
        stamp = (m.header.stamp.sec, m.header.stamp.nanosec)
        assert stamp == divmod((seq + 1) * 1_000_000, 1_000_000_000)  # lock-step: tick / 1 kHz
        want = live[stamp]
        fields = lambda j: [ns.float_bits(x) for x in (j.position[0], j.velocity[0], j.effort[0])]  # noqa: E731
        assert fields(m) == fields(want), seq
    assert max(m.position[0] for _s, m in got) > 0.01  # the piston moved
    with AnyReader([file]) as reader:
        (conn,) = [c for c in reader.connections if c.topic == "/joint_states"]
        assert conn.msgtype == "sensor_msgs/msg/JointState"
        msgs = [reader.deserialize(raw, conn.msgtype) for _c, _t, raw in reader.messages([conn])]
    assert len(msgs) == 120 and list(msgs[-1].name) == ["z_axis"]
    assert ns.float_bits(msgs[-1].effort[0]) == ns.float_bits(received[-1].effort[0])

    info = harness.replay("--info", file)
    assert info.returncode == 0, info.stderr
    for text in ["joints:    on `/joint_states`", "z_axis  cylinder on the valve", "bore = 0.025 m"]:
        assert text in info.stdout, (text, info.stdout)
    r = harness.replay(file)
    assert r.returncode == 0 and "identical" in r.stdout, r.stdout + r.stderr
    assert "120 steps" in r.stdout and "1 parameter changes" in r.stdout, r.stdout

    replayed = ros.subscribe("/joint_states", JointState, harness.DEEP)
    player = procs.start([harness.valve_sim_bin(), "replay", "--publish", "--loop", str(file)])
    ros.wait_matched(replayed, procs=[player])
    replayed.wait_for_count(50, timeout=30, procs=[player])
    code, _took = player.stop(signal.SIGINT)
    assert code == 0, player.log()
    recorded = {(m.header.stamp.sec, m.header.stamp.nanosec): m for _s, m in got}
    for r in replayed.received:
        m = r.msg
        assert list(m.name) == ["z_axis"] and m.header.frame_id == "valve_sim"
        assert fields(m) == fields(recorded[(m.header.stamp.sec, m.header.stamp.nanosec)])


def test_a_muscle_pair_recording_with_a_runtime_load_torque_replays_bit_for_bit(valve_sim, ros, workdir):
    """A terminal's joint parameter (`elbow.load_torque`) changed at run time is in the
    recording (on the flexor's schedule) and replay re-simulates the pair identically."""
    import signal


    p = ns.lockstep(valve_sim, ros, *PAIR, "-p", "record:=true")
    ns.step(ros, 8.0, 30, procs=[p])
    (r,) = ns.set_params(ros, {"elbow.load_torque": 1.5})
    assert r.successful, r.reason
    ns.step(ros, 2.0, 30, procs=[p])
    p.stop_cleanly(signal.SIGTERM)
    file = harness.recording(workdir)
    r = harness.replay(file)
    assert r.returncode == 0 and "identical" in r.stdout, r.stdout + r.stderr
    assert "60 steps" in r.stdout and "1 parameter changes" in r.stdout, r.stdout


# One DMSP-20 of 200 mm on the valve's port A (chambers 1) lifting its load (5 kg, 200 N).
MUSCLE = ["-p", "actuator:=muscle", "-p", "chambers:=1", "-p", "substeps:=10", "-p", "joint:=lift"]


def muscle_contraction(load: float, gauge: float = 6e5) -> float:
    """Static contraction z (m) of the DMSP-20 preset at `gauge` Pa holding `load` N: the
    model's Tondu-Lopez force F = pi r0^2 dp [a (1 - k eps)^2 - b] (src/model/actuator/
    muscle.rs), alpha0 and k fitted to 1500 N at eps = 0 and 6 bar, F = 0 at eps = 0.25:
    tan^2 alpha0 = 2 / (1 + 1500 / (pi r0^2 6e5)), a = 3 / tan^2 alpha0, b = 1 / sin^2 alpha0,
    k = (1 - sqrt(b / a)) / 0.25; F = load at eps = (1 - sqrt((b + load / (pi r0^2 dp)) / a)) / k.
    With r0 = 10 mm: pi r0^2 6e5 = 188.5 N, a = 13.437, b = 5.479, k = 1.4458; 200 N at 6 bar:
    eps = 0.2091, z = 41.82 mm; 400 N: z = 34.29 mm."""
    r0, length, force, max_eps = 0.01, 0.2, 1500.0, 0.25
    base = math.pi * r0 * r0 * 6e5
    tan2 = 2.0 / (1.0 + force / base)
    a, b = 3.0 / tan2, 1.0 / math.sin(math.atan(math.sqrt(tan2))) ** 2
    k = (1.0 - math.sqrt(b / a)) / max_eps
    area_dp = math.pi * r0 * r0 * gauge
    return length * (1.0 - math.sqrt((b + load / area_dp) / a)) / k


def test_a_single_muscle_contracts_when_pressurised_and_releases_when_vented(valve_sim, ros):
    """10 V opens port A to the 6 bar (gauge) supply: the muscle fills and contracts until its
    tension carries the load, at muscle_contraction(200 N) = 41.8 mm (of the 50 mm maximum).
    A heavier load (400 N, set while running) holds it at 34.3 mm. 0 V vents it: at ambient
    pressure it pulls nothing, and the load pushes it back onto its stop at z = 0 (the stop's
    1e6 N/m gives -F_load / 1e6 = -0.4 mm). Effort is the tension in N: the load at rest,
    0 vented."""
    p = ns.lockstep(valve_sim, ros, *MUSCLE)
    col = joint_states(ros, p)

    def hold(volts: float, ticks: int) -> JointState:
        # In steps of 250 ticks, each read before the next: a longer burst outruns the
        # subscription's history (harness.DEEP) and loses samples.
        for _ in range(ticks // 250):
            n = len(col)
            ns.step(ros, volts, 250, procs=[p])
            last = col.wait_for_count(n + 250, procs=[p])[-1]
        return last

    held = hold(10.0, 1500)
    assert list(held.name) == ["lift"]
    assert abs(held.position[0] - muscle_contraction(200.0)) < 1e-3, held.position
    assert abs(held.effort[0] - 200.0) < 5.0 and abs(held.velocity[0]) < 1e-2, held
    (r,) = ns.set_params(ros, {"load_force": 400.0})
    assert r.successful, r.reason
    heavy = hold(10.0, 1500)
    assert abs(heavy.position[0] - muscle_contraction(400.0)) < 1e-3, heavy.position
    assert abs(heavy.effort[0] - 400.0) < 5.0, heavy.effort
    vented = hold(0.0, 1500)
    assert -1e-3 < vented.position[0] < 0.0, vented.position
    assert abs(vented.effort[0]) < 1.0, vented.effort
    values = ns.get_params(ros, ["actuator", "muscle_preset", "muscle_length", "load_mass", "load_force"])
    assert values == {"actuator": "muscle", "muscle_preset": "dmsp_20", "muscle_length": 0.2, "load_mass": 5.0, "load_force": 400.0}
    d = ns.describe(ros, ["muscle_preset", "load_force"])
    assert d["muscle_preset"].read_only and not d["load_force"].read_only
