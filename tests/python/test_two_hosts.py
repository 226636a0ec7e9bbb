"""The node and its rclpy peer on two hosts: two network namespaces joined by a veth pair
(MTU 1500, like an Ethernet link) with multicast routed over it. The real node runs in one
(`ip netns exec A valve_sim ...`), two_hosts_peer.py, a real rclpy on Fast DDS with its default
transports, in the other; nothing travels over loopback or shared memory between them.

The namespaces, the link and the addresses (10.213.N.0/24, inside the namespaces only) are
this module's; they are removed afterwards, also when a test fails. Needs root (CI runs as
root) and `ip` from iproute2; skips and says why without them.

One run of the peer does every check (discovery takes seconds, so once); each test asserts on
one of its results.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any, Iterator

import pytest

import harness

HERE = Path(__file__).resolve().parent
RATE_WINDOW_S = 3.0  # per topic
DUMP_TIMEOUT_S = 15.0  # per one-call request; the peer gives up on a reply after this


def _ip(*args: str) -> None:
    r = subprocess.run(["ip", *args], capture_output=True, text=True, timeout=30)
    if r.returncode != 0:
        raise RuntimeError(f"`ip {' '.join(args)}` failed ({r.returncode}): {r.stderr.strip()}")


def _netns_refusal() -> str | None:
    """Why this machine cannot make network namespaces here, or None if it can."""
    if os.geteuid() != 0:
        return "needs root to make network namespaces (CI runs as root)"
    if shutil.which("ip") is None:
        return "needs `ip` from iproute2 (apt-get install iproute2)"
    return None


class TwoHosts:
    """Network namespaces A and B, joined by veth0 (A, 10.213.N.1) <-> veth0 (B, 10.213.N.2)."""

    def __init__(self, request: pytest.FixtureRequest) -> None:
        tag = f"vs2h-{os.getpid()}"
        self.a, self.b = f"{tag}-a", f"{tag}-b"
        subnet = 10 + os.getpid() % 240  # different runs side by side differ (cosmetic: per netns)
        self.addr_a, self.addr_b = f"10.213.{subnet}.1", f"10.213.{subnet}.2"
        for ns in (self.a, self.b):
            try:
                _ip("netns", "add", ns)
            except RuntimeError as e:
                pytest.skip(f"`ip netns add` refused here: {e}")
            request.addfinalizer(lambda ns=ns: _ip("netns", "del", ns))  # takes its end of the veth along
        try:
            _ip("link", "add", "veth0", "netns", self.a, "mtu", "1500", "type", "veth", "peer", "name", "veth0", "netns", self.b, "mtu", "1500")
        except RuntimeError as e:
            pytest.skip(f"a veth pair is refused here: {e}")
        for ns, addr in ((self.a, self.addr_a), (self.b, self.addr_b)):
            _ip("-n", ns, "link", "set", "lo", "up")
            _ip("-n", ns, "addr", "add", f"{addr}/24", "dev", "veth0")
            _ip("-n", ns, "link", "set", "veth0", "up")
            _ip("-n", ns, "route", "add", "224.0.0.0/4", "dev", "veth0")

    def exec(self, ns: str, *cmd: str) -> list[str]:
        return ["ip", "netns", "exec", ns, *cmd]


@pytest.fixture(scope="module")
def two_hosts(request: pytest.FixtureRequest) -> TwoHosts:
    reason = _netns_refusal()
    if reason:
        pytest.skip(reason)
    return TwoHosts(request)


@pytest.fixture(scope="module")
def peer_report(two_hosts: TwoHosts, tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Any]]:
    """Starts the node in A and runs two_hosts_peer.py in B; yields its checks, with the logs
    of both processes under "logs" for failure messages."""
    lease = harness.DomainLease()
    base = tmp_path_factory.mktemp("two_hosts")
    (base / "logs").mkdir()
    (base / "work").mkdir()
    group = harness.ProcessGroup(base / "logs", lease.domain_id, base / "work")
    try:
        node = group.start(two_hosts.exec(two_hosts.a, harness.valve_sim_bin(), "--ros-args", "-p", "record:=false"), name="valve_sim-A")
        peer = group.start(
            two_hosts.exec(two_hosts.b, sys.executable, str(HERE / "two_hosts_peer.py"), str(lease.domain_id), str(RATE_WINDOW_S), str(DUMP_TIMEOUT_S)),
            name="peer-B",
        )
        rc = peer.wait(150)
        node_running = node.running()
        logs = group.logs()
        assert rc == 0, f"two_hosts_peer.py exited with {rc}\n{logs}"
        lines = [line for line in peer.stdout().splitlines() if line.startswith("{")]
        assert lines, f"two_hosts_peer.py printed no JSON\n{logs}"
        report = json.loads(lines[-1])
        report["logs"] = logs
        report["node_running"] = node_running
        yield report
    finally:
        group.stop_all()
        lease.release()


def _check(report: dict[str, Any], name: str) -> dict[str, Any]:
    assert report["node_running"], f"the node exited during the run\n{report['logs']}"
    check = report["checks"].get(name)
    assert check is not None, f"check {name} did not run (discovery failed?): {report['checks']}\n{report['logs']}"
    assert check["ok"], f"{name} failed on the second host: {check['error']}\n{report['logs']}"
    return check


def test_two_hosts_are_joined_by_a_1500_byte_link_with_multicast_routed(two_hosts):
    out = subprocess.run(["ip", "-n", two_hosts.b, "-j", "link", "show", "veth0"], capture_output=True, text=True, check=True)
    assert json.loads(out.stdout)[0]["mtu"] == 1500
    routes = subprocess.run(["ip", "-n", two_hosts.a, "route", "show"], capture_output=True, text=True, check=True).stdout
    assert "224.0.0.0/4 dev veth0" in routes
    if shutil.which("ping"):
        ping = subprocess.run(two_hosts.exec(two_hosts.a, "ping", "-c", "1", "-W", "5", two_hosts.addr_b), capture_output=True, text=True)
        assert ping.returncode == 0, f"A cannot reach B: {ping.stdout}{ping.stderr}"


def test_peer_on_the_other_host_discovers_the_node_its_topics_and_services(peer_report):
    c = _check(peer_report, "discovery")
    assert "valve_sim_msgs/msg/ValveState" in c["topic_types"]["state"]
    assert "std_msgs/msg/Float64" in c["topic_types"]["command_voltage"]
    for srv in ("reset", "get_parameters", "describe_parameters", "set_parameters"):
        assert f"/valve_sim/{srv}" in c["services"], srv
    assert "/valve_sim/step" not in c["services"], "~/step is offered only in lockstep"


def test_topics_arrive_at_rate_hz_across_hosts(peer_report):
    c = _check(peer_report, "topics")
    for topic, rate in c["rates"].items():
        assert abs(rate - c["rate_hz"]) <= 0.05 * c["rate_hz"], f"{topic}: {rate:.1f} msg/s, expected {c['rate_hz']} ±5 %"


def test_command_from_the_other_host_drives_the_valve(peer_report):
    c = _check(peer_report, "command")
    assert c["applied_voltage"] == 8.0
    assert c["pressure_driven"] > c["pressure_before"]


def test_parameters_list_get_set_describe_across_hosts(peer_report):
    c = _check(peer_report, "parameters")
    assert c["names"] == sorted(c["names"]) and "supply_pressure" in c["names"]
    assert c["values"]["record"] is False and c["values"]["rate_hz"] == 1000.0
    assert c["set_ok"] == [True] and c["failsafe_after_set"] == 4.5
    assert c["out_of_range_rejected"] and "failsafe_voltage" in c["out_of_range_reason"]
    assert sorted(c["descriptions"]) == c["names"]
    assert "Pa" in c["descriptions"]["supply_pressure"]


def test_reset_service_across_hosts(peer_report):
    c = _check(peer_report, "reset")
    assert c["success"], c["message"]
    assert c["first_tick_after"] == 1


@pytest.mark.xfail(
    strict=True,
    reason="known failure: with default Fast DDS settings the reply to "
    "get_parameters for every parameter (larger than one datagram: rustdds sends it as DATA_FRAGs) "
    "never reaches the Fast DDS client, so `ros2 param dump` times out across hosts. Strict: the "
    "day it passes, this fails and the mark goes.",
)
def test_param_dump_in_one_call_each_across_hosts(peer_report):
    c = _check(peer_report, "dump")
    assert sorted(c["values"]) == c["names"] and c["descriptors"] == c["names"]
    assert c["values"]["failsafe_voltage"] == 4.5  # set by the parameters check before
