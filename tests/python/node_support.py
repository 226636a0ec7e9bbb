"""Helpers of the node tests (test_node_*.py): starting the node and waiting until it is
discovered, parameter-service calls, lock-step stepping, decoding /diagnostics."""

from __future__ import annotations

import math
import struct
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


def bits(state: ValveState) -> tuple:
    """Every field of a state, floats as their IEEE 754 bits, for bit-exact comparisons.
    (Not `serialize_message`: Fast CDR leaves its alignment padding uninitialised, so two
    serializations of equal messages can differ.)"""
    stamp = (state.header.stamp.sec, state.header.stamp.nanosec, state.header.frame_id)
    values = tuple(getattr(state, f) for f in STATE_FIELDS)
    return stamp + tuple(struct.pack("<d", v) if isinstance(v, float) else v for v in values)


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
    from pathlib import Path

    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    files = sorted((Path(workdir) / "recordings").glob("*.mcap"))
    assert len(files) == 1, f"expected one recording, found {files}"
    with open(files[0], "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [d for _s, ch, _m, d in reader.iter_decoded_messages(log_time_order=False) if ch.topic.endswith("/replay_schedule")]
