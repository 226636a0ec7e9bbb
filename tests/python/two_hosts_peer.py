"""The rclpy peer of test_two_hosts.py, run on the "other host" (a network namespace of its own:
`ip netns exec B python two_hosts_peer.py DOMAIN_ID RATE_WINDOW_S DUMP_TIMEOUT_S`).

It checks, in order, what a ROS user on a second machine would do with the node, and prints one
JSON object on stdout: {"checks": {NAME: {"ok": bool, "error": str | None, ...measurements}}}.
A failed check does not stop the others (except discovery: without it nothing else can work);
the test module asserts on each check separately. Order: discovery, topics, command,
parameters, reset, and the one-call `param dump` last (its failure must not disturb the rest).
"""

from __future__ import annotations

import json
import sys
import time
import traceback
from typing import Any, Callable

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters
from rclpy.parameter import parameter_value_to_python
from sensor_msgs.msg import FluidPressure
from std_msgs.msg import Float64
from std_srvs.srv import Trigger

import harness
import node_support as ns
from node_support import ValveState

TOPICS = {
    "spool_position": Float64,
    "mass_flow": Float64,
    "chamber_pressure": FluidPressure,
    "state": ValveState,
    "diagnostics": DiagnosticArray,
}


def discovery(ros: harness.RosPeer) -> dict[str, Any]:
    ros.wait_for_node("valve_sim", timeout=30)
    types = {t: ros.wait_for_topic(f"/{t}") for t in [*TOPICS, "command_voltage"]}
    harness.wait_until(lambda: "/valve_sim/reset" in dict(ros.node.get_service_names_and_types()), what="~/reset")
    return {"topic_types": types, "services": sorted(dict(ros.node.get_service_names_and_types()))}


def topic_rates(ros: harness.RosPeer, window_s: float) -> dict[str, Any]:
    """Messages per second on each data topic, counted by DDS source timestamps within a window
    (the node's rate as sent). One topic at a time, each through a reader keeping 1000 samples:
    the Python peer, not the node, is the bottleneck at 1 kHz, and a reader keeping 10 drops
    what arrives while its callback lags (a 936 msg/s "rate" of a node that missed no tick)."""
    rates = {}
    for topic in ("spool_position", "mass_flow", "chamber_pressure", "state"):
        stamps: list[int] = []
        sub = ros.node.create_subscription(
            TOPICS[topic], f"/{topic}", lambda _m, info: stamps.append(info["source_timestamp"]), harness.DEEP
        )
        harness.wait_until(lambda: stamps, what=f"a message on /{topic}")
        t0 = stamps[0]
        window = int(window_s * 1e9)
        harness.wait_until(lambda: stamps[-1] > t0 + window, timeout=window_s + 20, what=f"{window_s} s of /{topic}")
        ros.node.destroy_subscription(sub)
        rates[topic] = sum(1 for t in stamps if t < t0 + window) / window_s
    return {"rates": rates, "rate_hz": ns.get_params(ros, ["rate_hz"])["rate_hz"]}


def command(ros: harness.RosPeer) -> dict[str, Any]:
    states = ros.subscribe("/state", ValveState)
    pub = ros.publisher("/command_voltage", Float64)
    ros.wait_matched(pub)
    before = states.wait_for().pressure_a
    applied = ns.command(pub, states, 8.0, start=len(states) - 1)
    driven = states.wait_for(lambda s: s.pressure_a > before + 0.2e5, start=len(states) - 1)
    ns.command(pub, states, 5.0, start=len(states) - 1)
    ros.node.destroy_publisher(pub)
    ros.node.destroy_subscription(states.subscription)
    return {
        "applied_voltage": applied.applied_voltage,
        "pressure_before": before,
        "pressure_driven": driven.pressure_a,
    }


def parameters(ros: harness.RosPeer) -> dict[str, Any]:
    """list, get, set and describe, in calls of a few parameters each (as node_support does)."""
    names = ns.list_params(ros)
    values = ns.get_params(ros, names)
    results = ns.set_params(ros, {"failsafe_voltage": 4.5})
    after = ns.get_params(ros, ["failsafe_voltage"])["failsafe_voltage"]
    rejected = ns.set_params(ros, {"failsafe_voltage": 11.0})
    described = ns.describe(ros, names)
    return {
        "names": names,
        "values": values,
        "set_ok": [r.successful for r in results],
        "failsafe_after_set": after,
        "out_of_range_rejected": not rejected[0].successful,
        "out_of_range_reason": rejected[0].reason,
        "descriptions": {n: d.description for n, d in described.items()},
    }


def reset(ros: harness.RosPeer) -> dict[str, Any]:
    states = ros.subscribe("/state", ValveState)
    states.wait_for_count(2)
    r = ros.call(Trigger, "/valve_sim/reset", Trigger.Request())

    def boundary() -> Any:
        got = states.messages
        return next((got[i] for i in range(1, len(got)) if got[i].tick < got[i - 1].tick), None)

    after = harness.wait_until(boundary, what="the tick counter to restart after ~/reset")
    ros.node.destroy_subscription(states.subscription)
    return {"success": r.success, "message": r.message, "first_tick_after": after.tick}


def dump(ros: harness.RosPeer, timeout: float) -> dict[str, Any]:
    """What `ros2 param dump` does: every value in ONE get_parameters call and every descriptor
    in ONE describe_parameters call."""
    names = ns.list_params(ros)
    out: dict[str, Any] = {"names": names}
    t0 = time.monotonic()
    values = ros.call(GetParameters, "/valve_sim/get_parameters", GetParameters.Request(names=names), timeout=timeout)
    out["values"] = {n: parameter_value_to_python(v) for n, v in zip(names, values.values)}
    out["get_all_s"] = round(time.monotonic() - t0, 3)
    t0 = time.monotonic()
    req = DescribeParameters.Request(names=names)
    described = ros.call(DescribeParameters, "/valve_sim/describe_parameters", req, timeout=timeout)
    out["descriptors"] = sorted(d.name for d in described.descriptors)
    out["describe_all_s"] = round(time.monotonic() - t0, 3)
    return out


def run(name: str, checks: dict[str, Any], fn: Callable[[], dict[str, Any]]) -> bool:
    t0 = time.monotonic()
    try:
        checks[name] = {"ok": True, "error": None, **fn()}
    except Exception as e:  # reported to the test, which asserts on it
        checks[name] = {"ok": False, "error": f"{type(e).__name__}: {e}\n{traceback.format_exc()}"}
    checks[name]["seconds"] = round(time.monotonic() - t0, 3)
    print(f"{name}: {'ok' if checks[name]['ok'] else 'FAILED'} in {checks[name]['seconds']} s", file=sys.stderr, flush=True)
    return checks[name]["ok"]


def main() -> int:
    domain, window_s, dump_timeout = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
    ros = harness.RosPeer(domain, "two_hosts_peer")
    checks: dict[str, Any] = {}
    try:
        if run("discovery", checks, lambda: discovery(ros)):
            run("topics", checks, lambda: topic_rates(ros, window_s))
            run("command", checks, lambda: command(ros))
            run("parameters", checks, lambda: parameters(ros))
            run("reset", checks, lambda: reset(ros))
            run("dump", checks, lambda: dump(ros, dump_timeout))
    finally:
        print(json.dumps({"checks": checks}), flush=True)
        ros.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
