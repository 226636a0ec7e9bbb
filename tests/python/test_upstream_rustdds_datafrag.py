"""Known upstream failure, pinned: a Fast DDS service client never gets a fragmented reply from
the node, because rustdds 0.15.1 writes a malformed DATA_FRAG whenever the sample carries inline
QoS, and every service reply does (the related sample identity the client matches replies by).
The report, with the capture: docs/upstream-rustdds-datafrag.md.

rustdds fragments a sample larger than one datagram, sized by the smallest MTU among the
interfaces the reader advertises. Fast DDS advertises every non-loopback interface, so on any
host with an Ethernet-sized interface the ~2.5 KB reply to "every value" and the larger one to
"every description" are fragmented, and `ros2 param dump` times out with default settings.

The test is strict: the day a fixed rustdds is pinned it passes, pytest reports XPASS as a
failure, and this file, the docs entry and the README's Known limitations must go.
"""

from __future__ import annotations

import json
import subprocess

import pytest
from rcl_interfaces.srv import DescribeParameters, GetParameters
from rclpy.parameter import parameter_value_to_python

import harness
import node_support as ns

#: The largest reply asked for here (every value, 2512 bytes of CDR for the 51 parameters) goes
#: in one DATA only if the reader's datagram budget (MTU - 48 bytes of IP/UDP/RTPS headers)
#: holds it plus a HEARTBEAT (32) and the DATA header (48): an MTU of at least 2640 bytes.
FRAGMENTING_MTU = 2640

REASON = (
    "rustdds 0.15.1 DataFrag::write_to serializes inline_qos as Option<ParameterList> (a 0x01 tag "
    "byte before the parameter list), so Fast DDS drops every fragmented service reply "
    "(docs/upstream-rustdds-datafrag.md)"
)


def smallest_advertised_mtu() -> int | None:
    """The smallest MTU among this host's non-loopback IPv4 interfaces that are up: what a Fast
    DDS peer with default transports advertises, and what rustdds sizes its datagrams by."""
    out = subprocess.run(["ip", "-j", "-4", "addr", "show", "up"], capture_output=True, text=True, check=True).stdout
    mtus = [i["mtu"] for i in json.loads(out) if "LOOPBACK" not in i.get("flags", []) and i.get("addr_info")]
    return min(mtus, default=None)


@pytest.mark.xfail(strict=True, raises=harness.WaitTimeout, reason=REASON)
def test_rustdds_datafrag_inline_qos_param_dump_in_one_call_with_default_fast_dds(valve_sim, ros):
    """What `ros2 param dump` does, from a peer with default Fast DDS settings (no profile):
    list, then every value in one call, then every description in one call."""
    mtu = smallest_advertised_mtu()
    if mtu is None or mtu >= FRAGMENTING_MTU:
        pytest.skip(f"no interface here makes rustdds fragment the reply (smallest non-loopback MTU: {mtu})")
    ns.start(valve_sim, ros, "-p", "record:=false", "-p", "failsafe_voltage:=4.5")
    names = ns.list_params(ros)  # about 1.1 KB: one DATA, delivered
    node = ns.fqn()
    values = ros.call(GetParameters, f"{node}/get_parameters", GetParameters.Request(names=names), timeout=10).values
    described = ros.call(DescribeParameters, f"{node}/describe_parameters", DescribeParameters.Request(names=names), timeout=10)
    by_name = dict(zip(names, (parameter_value_to_python(v) for v in values)))
    assert len(values) == len(names) and by_name["failsafe_voltage"] == 4.5 and by_name["record"] is False
    assert [d.name for d in described.descriptors] == names
