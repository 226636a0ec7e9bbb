"""Helpers of the tests of the node and its recordings: starting the node and waiting until it
is discovered, parameter-service calls, lock-step stepping (one valve or a terminal), decoding
/diagnostics, and reading MCAP recordings with the third-party readers (`mcap` with
`mcap-ros2-support`, imported where used: the Jazzy peer's venv has no MCAP readers)."""

from __future__ import annotations

import json
import math
import os
import struct
import subprocess
import sys
from pathlib import Path
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters, SetParameters, SetParametersAtomically
from rclpy.parameter import parameter_value_to_python
from valve_sim_msgs.msg import ValveState
from valve_sim_msgs.srv import Step

import harness

STATE_FIELDS = [f for f in ValveState.get_fields_and_field_types() if f != "header"]


def start(valve_sim: Any, ros: harness.RosPeer, *ros_args: str, name: str = "valve_sim", ns: str = "/") -> Any:
    """Starts the node with `--ros-args *ros_args` and waits until the peer sees it."""
    proc = valve_sim("--ros-args", *ros_args) if ros_args else valve_sim()
    ros.wait_for_node(name, ns, procs=[proc])
    return proc


def command(pub: Any, states: Any, volts: float, procs: Any = (), start: int = 0) -> ValveState:
    """Publishes `volts` every 50 ms (like `ros2 topic pub -r 20`) until a state on `states`
    (from index `start`) shows it applied; returns that state. The first samples after a
    publisher appears can be lost while the node's reader is still matching it."""
    from std_msgs.msg import Float64

    def applied() -> Any:
        pub.publish(Float64(data=volts))
        return next((s for s in states.messages[start:] if s.applied_voltage == volts), None)

    return harness.wait_until(applied, what=f"{volts} V applied", interval=0.05, procs=procs)


def fqn(name: str = "valve_sim", ns: str = "/") -> str:
    return f"{ns.rstrip('/')}/{name}"


def lockstep(valve_sim: Any, ros: harness.RosPeer, *ros_args: str, ns: str = "/") -> Any:
    """A node in lock-step mode (no recording), discovered and with its ~/step service up."""
    proc = start(valve_sim, ros, "-r", f"__ns:={ns}", "-p", "clock_mode:=lockstep", "-p", "record:=false", *ros_args, ns=ns)
    return proc


def step(ros: harness.RosPeer, command: float, ticks: int, node: str = "/valve_sim", procs: Any = ()) -> ValveState:
    """Calls `~/step`; asserts success; returns the state after the last tick."""
    r = ros.call(Step, f"{node}/step", Step.Request(command_voltage=command, ticks=ticks), procs=procs)
    assert r.success, r.message
    return r.state


def to_value(v: Any) -> ParameterValue:
    if isinstance(v, bool):
        return ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=v)
    if isinstance(v, int):
        return ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=v)
    if isinstance(v, float):
        return ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=v)
    return ParameterValue(type=ParameterType.PARAMETER_STRING, string_value=str(v))


def list_params(ros: harness.RosPeer, node: str = "/valve_sim") -> list[str]:
    return list(ros.call(ListParameters, f"{node}/list_parameters", ListParameters.Request()).result.names)


LOOPBACK_PROFILE = Path(__file__).resolve().parents[2] / "launch_configs" / "fastdds_localhost.xml"


def list_params_on_this_host(ros: harness.RosPeer, node: str = "/valve_sim") -> list[str]:
    """`ros2 param list` of a node on this host, in ONE call: from a client process with the
    loopback-only profile, because a single valve's list (about 1.3 kB) no longer fits one
    datagram of this machine's 1400-byte MTU and rustdds fragments service replies wrongly
    (README.md, "Known limitations"; on a 1500-byte MTU, or across hosts, it fits)."""
    profile = {"FASTDDS_DEFAULT_PROFILES_FILE": str(LOOPBACK_PROFILE), "FASTRTPS_DEFAULT_PROFILES_FILE": str(LOOPBACK_PROFILE)}
    client = Path(__file__).resolve().parent / "param_dump_client.py"
    run = [sys.executable, str(client), str(ros.domain_id), node, "--list"]
    out = subprocess.run(run, env={**os.environ, **profile}, capture_output=True, text=True, timeout=90)
    assert out.returncode == 0, out.stderr
    return json.loads(out.stdout)


# rustdds 0.15 splits a reply larger than one datagram (~1.3 kB with this machine's 1400-byte
# MTU) into DATA_FRAGs, and writes every DATA_FRAG that carries inline QoS (every service
# reply) malformed, so Fast DDS drops it (docs/upstream-rustdds-datafrag.md; a fragmented topic
# sample has no inline QoS and arrives fine). This peer keeps Fast DDS's default transports, as a
# user's would, so it asks for a few parameters per call (README.md, "Known limitations";
# test_param_dump_in_one_call_with_the_loopback_fast_dds_profile covers the one-call fix).
BATCH = 8
DESCRIBE_BATCH = 2  # descriptors are 200-700 bytes each: two fit one datagram (see BATCH)


def _batches(names: list[str], n: int = BATCH) -> list[list[str]]:
    return [names[i : i + n] for i in range(0, len(names), n)]


def get_params(ros: harness.RosPeer, names: list[str], node: str = "/valve_sim") -> dict[str, Any]:
    out = {}
    for batch in _batches(names):
        r = ros.call(GetParameters, f"{node}/get_parameters", GetParameters.Request(names=batch))
        out.update({n: parameter_value_to_python(v) for n, v in zip(batch, r.values)})
    return out


def describe(ros: harness.RosPeer, names: list[str], node: str = "/valve_sim") -> dict[str, Any]:
    out = {}
    for batch in _batches(names, DESCRIBE_BATCH):
        r = ros.call(DescribeParameters, f"{node}/describe_parameters", DescribeParameters.Request(names=batch))
        out.update({d.name: d for d in r.descriptors})
    return out


def set_params(ros: harness.RosPeer, values: dict[str, Any], node: str = "/valve_sim") -> list[Any]:
    """Sets each parameter (one result per parameter)."""
    req = SetParameters.Request(parameters=[Parameter(name=n, value=to_value(v)) for n, v in values.items()])
    return list(ros.call(SetParameters, f"{node}/set_parameters", req).results)


def set_atomically(ros: harness.RosPeer, values: dict[str, Any], node: str = "/valve_sim") -> Any:
    req = SetParametersAtomically.Request(parameters=[Parameter(name=n, value=to_value(v)) for n, v in values.items()])
    return ros.call(SetParametersAtomically, f"{node}/set_parameters_atomically", req).result


def float_bits(x: float) -> bytes:
    """The IEEE 754 bits of a float (NaN payloads and the sign of zero included)."""
    return struct.pack("<d", x)


def bits(state: ValveState) -> tuple:
    """Every field of a state, floats as their IEEE 754 bits, for bit-exact comparisons.
    (Not `serialize_message`: Fast CDR leaves its alignment padding uninitialised, so two
    serializations of equal messages can differ.)"""
    stamp = (state.header.stamp.sec, state.header.stamp.nanosec, state.header.frame_id)
    values = tuple(getattr(state, f) for f in STATE_FIELDS)
    return stamp + tuple(float_bits(v) if isinstance(v, float) else v for v in values)


def finite(state: ValveState) -> bool:
    return all(math.isfinite(getattr(state, f)) for f in STATE_FIELDS if isinstance(getattr(state, f), float))


def diag_status(array: DiagnosticArray, part: str) -> tuple[int, str, dict[str, str]]:
    """(level, message, values) of the status whose name ends with `: part`."""
    for s in array.status:
        if s.name.endswith(f": {part}"):
            level = s.level[0] if isinstance(s.level, (bytes, bytearray)) else int(s.level)
            return level, s.message, {kv.key: kv.value for kv in s.values}
    raise AssertionError(f"no `{part}` status in {[s.name for s in array.status]}")


def recorded_schedule(workdir: Any) -> list[Any]:
    """The replay schedule (valve_sim_msgs/msg/ScheduleEvent) of the one recording in
    `workdir/recordings`, in file order, decoded with the schema stored in the file."""
    return [d for topic, *_rest, d in decode_all(harness.recording(workdir)) if topic.endswith("/replay_schedule")]


def decode_all(path: Any) -> list[tuple]:
    """Every message of a finalized MCAP file in file order, decoded with the schemas stored in
    it: [(topic, schema name, log_time, publish_time, sequence, decoded)]."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = []
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            out.append((channel.topic, schema.name, message.log_time, message.publish_time, message.sequence, decoded))
    return out


def decode_readable_part(path: Any) -> tuple[list[tuple], Exception | None]:
    """What the linear reader gets out of an MCAP file that may be truncated:
    ([(topic, message, decoded)], the error that ended the reading or None)."""
    from mcap.exceptions import McapError
    from mcap.reader import NonSeekingReader
    from mcap_ros2.decoder import DecoderFactory

    got, error = [], None
    with open(path, "rb") as f:
        try:
            reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
            for _schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
                got.append((channel.topic, message, decoded))
        except (McapError, EOFError, ValueError) as e:
            error = e
    return got, error


# --------------------------------------------------------------------------- a valve terminal


def applied(states: Any) -> list[float]:
    """The applied voltage of each valve of a ValveStateArray."""
    return [s.applied_voltage for s in states.states]


def step_until(ros: harness.RosPeer, col: Any, publish: Any, done: Any, proc: Any) -> Any:
    """Publishes (`publish()`), advances one lock-step tick, until the last message on `col`
    (a ValveStateArray collector) satisfies `done`; returns it. Commands on topics are taken at
    the next `~/step`; the first samples after a publisher appears can be lost while the node's
    reader matches it, hence the repetition."""

    def once() -> Any:
        publish()
        n = len(col)
        step(ros, math.nan, 1, procs=[proc])
        col.wait_for_count(n + 1, procs=[proc])
        s = col.messages[-1]
        return s if done(s) else None

    return harness.wait_until(once, what="the commanded setpoints applied", interval=0.05, procs=[proc])
