"""The generated valve_sim_msgs types (built from msg/ and srv/ by the real rosidl toolchain)
match the .msg/.srv sources field for field, and their C type support works on the wire."""

from __future__ import annotations

import importlib
import math
import re
from pathlib import Path

import pytest
from rclpy.serialization import deserialize_message, serialize_message
from valve_sim_msgs.msg import ValveState
from valve_sim_msgs.srv import Step

REPO = Path(__file__).resolve().parents[2]
MSG_FILES = sorted((REPO / "msg").glob("*.msg"))
SRV_FILES = sorted((REPO / "srv").glob("*.srv"))

# .msg primitive type -> the name rosidl_generator_py reports in get_fields_and_field_types()
_PY_TYPE = {"float64": "double", "float32": "float", "bool": "boolean"}
_FIELD = re.compile(r"^(?P<type>[A-Za-z][\w/]*)(?P<bound><=\d+)?(?P<array>\[(?:<=)?\d*\])?\s+(?P<name>[a-z]\w*)(?:\s+\S.*)?$")
_CONST = re.compile(r"^([A-Za-z]\w*)\s+([A-Z][A-Z0-9_]*)\s*=\s*(\S+)$")


def generated_type_name(typ: str, bound: str | None, array: str | None) -> str:
    """The type name rosidl_generator_py gives a .msg field type: float64 -> double,
    pkg/msg/T -> pkg/T, string<=N -> string<N>, T[] -> sequence<T>, T[<=N] -> sequence<T, N>,
    T[N] -> T[N]."""
    if "/" in typ:
        parts = typ.split("/")
        typ = f"{parts[0]}/{parts[-1]}"
    typ = _PY_TYPE.get(typ, typ)
    if bound:
        typ = f"{typ}<{bound[2:]}>"
    if array == "[]":
        return f"sequence<{typ}>"
    if array and array.startswith("[<="):
        return f"sequence<{typ}, {array[3:-1]}>"
    return f"{typ}{array or ''}"


def parse_interface(text: str) -> tuple[list[tuple[str, str]], dict[str, str]]:
    """(fields as (name, generated type name), constants name -> value) of one .msg section."""
    fields, consts = [], {}
    for raw in text.splitlines():
        line = raw.split("#", 1)[0].strip()
        if not line:
            continue
        if m := _CONST.match(line):
            consts[m[2]] = m[3]
        elif m := _FIELD.match(line):
            fields.append((m["name"], generated_type_name(m["type"], m["bound"], m["array"])))
        else:
            raise AssertionError(f"unparsed interface line: {raw!r}")
    return fields, consts


def test_the_package_has_the_interfaces_the_node_uses():
    assert REPO / "msg" / "ValveState.msg" in MSG_FILES
    assert REPO / "srv" / "Step.srv" in SRV_FILES


@pytest.mark.parametrize("path", MSG_FILES, ids=lambda p: p.name)
def test_generated_message_matches_its_msg_file(path: Path):
    msg_type = getattr(importlib.import_module("valve_sim_msgs.msg"), path.stem)
    fields, consts = parse_interface(path.read_text())
    assert list(msg_type.get_fields_and_field_types().items()) == fields
    for name, value in consts.items():
        assert getattr(msg_type, name) == int(value), name
    # The C type support of every message loads and round-trips the default message.
    assert deserialize_message(serialize_message(msg_type()), msg_type) == msg_type()


@pytest.mark.parametrize("path", SRV_FILES, ids=lambda p: p.name)
def test_generated_service_matches_its_srv_file(path: Path):
    srv_type = getattr(importlib.import_module("valve_sim_msgs.srv"), path.stem)
    request_text, response_text = re.split(r"^---\s*$", path.read_text(), maxsplit=1, flags=re.M)
    assert list(srv_type.Request.get_fields_and_field_types().items()) == parse_interface(request_text)[0]
    assert list(srv_type.Response.get_fields_and_field_types().items()) == parse_interface(response_text)[0]


def test_step_response_carries_a_valve_state():
    assert Step.Response.get_fields_and_field_types()["state"] == "valve_sim_msgs/ValveState"
    assert ValveState.FLOW_REGIME_CHOKED != ValveState.FLOW_REGIME_CLOSED


def test_valve_state_field_types_are_enforced():
    m = ValveState(check_fields=True)  # what ROS_PYTHON_CHECK_FIELDS=1 turns on everywhere
    with pytest.raises((AssertionError, TypeError)):
        m.tick = -1  # uint64
    with pytest.raises((AssertionError, TypeError)):
        m.flow_regime = 256  # uint8
    with pytest.raises((AssertionError, TypeError)):
        m.pressure_a = "high"  # float64
    m.pressure_a = 6.0e5
    assert m.pressure_a == 6.0e5


def test_valve_state_round_trips_through_cdr():
    fields = ValveState.get_fields_and_field_types()
    m = ValveState()
    m.header.stamp.sec, m.header.stamp.nanosec, m.header.frame_id = 1765637000, 999_999_999, "valve_sim"
    for i, (name, typ) in enumerate(fields.items()):
        if typ == "double":
            setattr(m, name, (i + 1) * 1.25e-3 - 0.5)
        elif typ.startswith("uint"):
            setattr(m, name, {"uint8": 3, "uint32": 2**32 - 1, "uint64": 2**64 - 1}[typ] - i % 2)
    m.mass_flow = math.inf
    wire = serialize_message(m)
    assert wire[:4] == b"\x00\x01\x00\x00"  # CDR little endian encapsulation
    back = deserialize_message(wire, ValveState)
    assert back == m
    assert back.header.frame_id == "valve_sim" and back.header.stamp.nanosec == 999_999_999


def test_step_request_and_response_round_trip():
    req = Step.Request(command_voltage=math.nan, ticks=1000)
    back = deserialize_message(serialize_message(req), Step.Request)
    assert math.isnan(back.command_voltage) and back.ticks == 1000
    resp = Step.Response(success=True, message="ok", state=ValveState(tick=42, spool_position=1e-4))
    back = deserialize_message(serialize_message(resp), Step.Response)
    assert back == resp and back.state.tick == 42


def test_valve_state_and_step_work_between_rclpy_peers(make_ros_peer):
    a, b = make_ros_peer("msgs_a"), make_ros_peer("msgs_b")
    col = b.subscribe("/msgs_check/state", ValveState)
    pub = a.publisher("/msgs_check/state", ValveState)
    a.wait_matched(pub)
    pub.publish(ValveState(tick=9, pressure_a=4.2e5, flow_regime=ValveState.FLOW_REGIME_CHOKED))
    got = col.wait_for(lambda m: m.tick == 9)
    assert got.pressure_a == 4.2e5 and got.flow_regime == ValveState.FLOW_REGIME_CHOKED
    assert b.topics()["/msgs_check/state"] == ["valve_sim_msgs/msg/ValveState"]

    def step(req: Step.Request, resp: Step.Response) -> Step.Response:
        resp.success, resp.message = True, f"{req.ticks} ticks"
        resp.state.tick = req.ticks
        resp.state.command_voltage = req.command_voltage
        return resp

    a.node.create_service(Step, "/msgs_check/step", step)
    resp = b.call(Step, "/msgs_check/step", Step.Request(command_voltage=7.5, ticks=12))
    assert resp.success and resp.message == "12 ticks"
    assert resp.state.tick == 12 and resp.state.command_voltage == 7.5
