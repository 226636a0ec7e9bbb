"""Parameters through the standard rcl_interfaces services, as `ros2 param` and rclpy's
parameter client use them."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
from rcl_interfaces.msg import ParameterType

import node_support as ns

HERE = Path(__file__).resolve().parent
LOOPBACK_PROFILE = HERE.parents[1] / "launch_configs" / "fastdds_localhost.xml"

NODE_PARAMS = {
    "preset": ParameterType.PARAMETER_STRING,
    "clock_mode": ParameterType.PARAMETER_STRING,
    "real_time_factor": ParameterType.PARAMETER_DOUBLE,
    "command_timeout": ParameterType.PARAMETER_DOUBLE,
    "failsafe_voltage": ParameterType.PARAMETER_DOUBLE,
    "record": ParameterType.PARAMETER_BOOL,
    "record_dir": ParameterType.PARAMETER_STRING,
    "record_max_duration": ParameterType.PARAMETER_DOUBLE,
    "record_max_size": ParameterType.PARAMETER_INTEGER,
    "cpu_dma_latency_us": ParameterType.PARAMETER_INTEGER,
    "use_sim_time": ParameterType.PARAMETER_BOOL,
}
MODEL_PARAMS = ["flow_model", "rate_hz", "substeps", "supply_pressure", "exhaust_pressure", "volume_a", "x_max"]


def test_list_get_describe(valve_sim, ros):
    ns.start(valve_sim, ros, "-p", "record:=false", "-p", "failsafe_voltage:=4.5")
    names = ns.list_params_on_this_host(ros)
    assert names == sorted(names)
    for n in [*NODE_PARAMS, *MODEL_PARAMS]:
        assert n in names, n
    values = ns.get_params(ros, names)
    assert values["failsafe_voltage"] == 4.5 and values["record"] is False
    assert values["clock_mode"] == "wall" and values["command_timeout"] == 0.0
    assert values["rate_hz"] == 1000.0 and values["cpu_dma_latency_us"] == -1
    d = ns.describe(ros, names + ["no_such_parameter"])
    for n, t in NODE_PARAMS.items():
        assert d[n].type == t, n
    for n in names:
        assert len(d[n].description) > 20, (n, d[n].description)
    # Units and ranges are in the descriptions and the numeric ranges.
    sp = d["supply_pressure"]
    assert "Pa" in sp.description and not sp.read_only
    assert len(sp.floating_point_range) == 1 and sp.floating_point_range[0].from_value > 0
    assert d["rate_hz"].read_only and "Read-only" in d["rate_hz"].description
    assert d["clock_mode"].read_only and "lockstep" in d["clock_mode"].description
    assert d["failsafe_voltage"].floating_point_range[0].to_value == 10.0 and "V" in d["failsafe_voltage"].description
    assert d["substeps"].type == ParameterType.PARAMETER_INTEGER and len(d["substeps"].integer_range) == 1
    assert d["no_such_parameter"].type == ParameterType.PARAMETER_NOT_SET
    assert ns.get_params(ros, ["no_such_parameter"])["no_such_parameter"] is None


def _settled_pressure(ros, proc, ticks):
    """Drives the lock-step node at 7.5 V for `ticks` ticks from its initial state."""
    from std_srvs.srv import Trigger

    assert ros.call(Trigger, "/valve_sim/reset", Trigger.Request(), procs=[proc]).success
    return ns.step(ros, 7.5, ticks, procs=[proc]).pressure_a


def test_valid_set_changes_behaviour(valve_sim, ros):
    p = ns.lockstep(valve_sim, ros)
    rate = int(ns.get_params(ros, ["rate_hz"])["rate_hz"])
    supply = ns.get_params(ros, ["supply_pressure"])["supply_pressure"]
    p1 = _settled_pressure(ros, p, 3 * rate)
    higher = supply + 1.5e5
    (r,) = ns.set_params(ros, {"supply_pressure": higher})
    assert r.successful, r.reason
    assert ns.get_params(ros, ["supply_pressure"])["supply_pressure"] == higher
    p2 = _settled_pressure(ros, p, 3 * rate)
    assert p2 > p1 + 1e5, (p1, p2)
    state = ns.step(ros, 7.5, 1, procs=[p])
    assert state.supply_pressure == higher
    # An integer where a double is expected is taken as that number (`ros2 param set ... 600000`).
    (r,) = ns.set_params(ros, {"supply_pressure": 600000})
    assert r.successful, r.reason
    assert ns.step(ros, 7.5, 1, procs=[p]).supply_pressure == 600000.0


@pytest.mark.parametrize(
    "name, value, reason",
    [
        ("supply_pressure", -5.0, "supply_pressure"),
        ("supply_pressure", "high", "not a number"),
        ("failsafe_voltage", 12.0, "failsafe_voltage"),
        ("rate_hz", 500.0, "read-only"),
        ("clock_mode", "sim", "read-only"),
        ("preset", "mpye_5_1_8_hf", "read-only"),
        ("no_such_parameter", 1.0, "unknown"),
    ],
)
def test_invalid_set_is_rejected_and_changes_nothing(valve_sim, ros, name, value, reason):
    p = ns.lockstep(valve_sim, ros)
    names = ns.list_params_on_this_host(ros)
    before = ns.get_params(ros, names)
    s0 = ns.step(ros, 7.5, 100, procs=[p])
    (r,) = ns.set_params(ros, {name: value})
    assert not r.successful and reason in r.reason, r.reason
    assert ns.get_params(ros, names) == before
    s1 = ns.step(ros, 7.5, 1, procs=[p])
    assert (s1.supply_pressure, s1.exhaust_pressure) == (s0.supply_pressure, s0.exhaust_pressure)


def test_atomic_set_is_all_or_nothing(valve_sim, ros):
    ns.lockstep(valve_sim, ros)
    before = ns.get_params(ros, ["failsafe_voltage", "command_timeout"])
    r = ns.set_atomically(ros, {"failsafe_voltage": 4.0, "command_timeout": -1.0})
    assert not r.successful and "command_timeout" in r.reason
    assert ns.get_params(ros, ["failsafe_voltage", "command_timeout"]) == before
    r = ns.set_atomically(ros, {"failsafe_voltage": 4.0, "command_timeout": 0.25})
    assert r.successful, r.reason
    assert ns.get_params(ros, ["failsafe_voltage", "command_timeout"]) == {"failsafe_voltage": 4.0, "command_timeout": 0.25}


def test_watchdog_trips_and_recovers_deterministically_in_lockstep(valve_sim, ros):
    p = ns.lockstep(valve_sim, ros, "-p", "command_timeout:=0.05", "-p", "failsafe_voltage:=4.0")
    rate = ns.get_params(ros, ["rate_hz"])["rate_hz"]
    limit = round(0.05 * rate)
    assert ns.step(ros, 7.5, 1, procs=[p]).applied_voltage == 7.5
    assert ns.step(ros, float("nan"), limit - 2, procs=[p]).applied_voltage == 7.5
    tripped = ns.step(ros, float("nan"), 2, procs=[p])
    assert tripped.applied_voltage == 4.0 and tripped.command_voltage == 4.0
    assert ns.step(ros, 6.0, 1, procs=[p]).applied_voltage == 6.0
    # A runtime change of the timeout applies at the next tick.
    (r,) = ns.set_params(ros, {"command_timeout": 0.0})
    assert r.successful
    assert ns.step(ros, float("nan"), 5 * limit, procs=[p]).applied_voltage == 6.0


def test_param_dump_in_one_call_with_the_loopback_fast_dds_profile(valve_sim, ros, procs):
    """`ros2 param dump` asks for every value in one call; the reply is larger than a 1400-byte
    datagram. A Fast DDS client that uses launch_configs/fastdds_localhost.xml gets it whole."""
    p = ns.start(valve_sim, ros, "-p", "record:=false", "-p", "failsafe_voltage:=4.5")
    names = ns.list_params_on_this_host(ros)
    client = procs.start(
        [sys.executable, str(HERE / "param_dump_client.py"), str(ros.domain_id), "/valve_sim"],
        # Fast DDS 3 (Kilted) reads FASTDDS_DEFAULT_PROFILES_FILE, Fast DDS 2 (Jazzy's 2.14,
        # Humble's 2.6) only FASTRTPS_DEFAULT_PROFILES_FILE: a user sets both.
        env={"FASTDDS_DEFAULT_PROFILES_FILE": str(LOOPBACK_PROFILE), "FASTRTPS_DEFAULT_PROFILES_FILE": str(LOOPBACK_PROFILE)},
    )
    assert client.wait(90) == 0, client.log()
    p.check_running()
    dump = json.loads(client.stdout())
    assert sorted(dump["values"]) == names and sorted(dump["descriptors"]) == names
    assert dump["values"]["failsafe_voltage"] == 4.5 and dump["values"]["record"] is False
    assert dump["values"] == ns.get_params(ros, names)
    assert "Pa" in dump["descriptors"]["supply_pressure"]
