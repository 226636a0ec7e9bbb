"""The harness itself: rclpy peers on one domain talk, other domains stay apart, and managed
processes are ended and reported. Runs without the node, so a harness bug shows up as itself."""

from __future__ import annotations

import signal
import sys
import time
from pathlib import Path

import pytest
from rclpy.qos import QoSProfile
from std_msgs.msg import Float64, String
from std_srvs.srv import Trigger

import harness


def test_pub_sub_round_trip_between_two_contexts(make_ros_peer):
    a, b = make_ros_peer("peer_a"), make_ros_peer("peer_b")
    b.wait_for_node("peer_a")
    deep = QoSProfile(depth=50)  # reliable keep-last 50: nothing is overwritten before it is sent
    col = b.subscribe("/harness_check", Float64, deep)
    pub = a.publisher("/harness_check", Float64, deep)
    a.wait_matched(pub)
    b.wait_matched(col)
    for i in range(20):
        pub.publish(Float64(data=float(i)))
    msgs = col.wait_for_count(20)
    assert [m.data for m in msgs] == [float(i) for i in range(20)]  # reliable: all, in order
    assert b.topics()["/harness_check"] == ["std_msgs/msg/Float64"]


def test_sensor_qos_subscription_matches_a_default_publisher(make_ros_peer):
    a, b = make_ros_peer("peer_a"), make_ros_peer("peer_b")
    pub = a.publisher("/harness_qos", String, harness.DEFAULT_QOS)
    col = b.subscribe("/harness_qos", String, harness.SENSOR_QOS)
    a.wait_matched(pub)
    msg = None
    # Best effort may drop the first messages right after matching: publish until one lands.
    for i in range(200):
        pub.publish(String(data=f"hello {i}"))
        if len(col):
            msg = col.messages[0]
            break
        time.sleep(0.01)
    assert msg is not None and msg.data.startswith("hello ")


def test_service_call_between_two_contexts(make_ros_peer):
    a, b = make_ros_peer("server"), make_ros_peer("client")

    def pong(_req: Trigger.Request, resp: Trigger.Response) -> Trigger.Response:
        resp.success, resp.message = True, "pong"
        return resp

    a.node.create_service(Trigger, "/harness_trigger", pong)
    resp = b.call(Trigger, "/harness_trigger", Trigger.Request())
    assert resp.success and resp.message == "pong"


def test_domains_are_isolated(ros_domain):
    other = harness.DomainLease()
    try:
        assert other.domain_id != ros_domain
        here, there = harness.RosPeer(ros_domain, "here"), harness.RosPeer(other.domain_id, "there")
        try:
            buddy = harness.RosPeer(ros_domain, "buddy")
            try:
                here.wait_for_node("buddy")  # discovery works on this domain...
                assert ("there", "/") not in here.node_names()  # ...and stops at its edge
                assert ("here", "/") not in there.node_names()
            finally:
                buddy.close()
        finally:
            here.close()
            there.close()
    finally:
        other.release()


def test_domain_leases_are_exclusive():
    leases = [harness.DomainLease() for _ in range(5)]
    try:
        ids = [lease.domain_id for lease in leases]
        assert len(set(ids)) == 5 and all(i in harness.DOMAIN_IDS for i in ids) and 0 not in ids
    finally:
        for lease in leases:
            lease.release()


def test_process_gets_domain_and_is_killed_when_it_ignores_sigterm(procs, ros_domain):
    script = (
        "import os, signal, sys, time\n"
        "signal.signal(signal.SIGTERM, signal.SIG_IGN)\n"
        "print('domain', os.environ['ROS_DOMAIN_ID'], flush=True)\n"
        "print('to stderr', file=sys.stderr, flush=True)\n"
        "time.sleep(600)\n"
    )
    p = procs.start([sys.executable, "-c", script], name="stubborn")
    harness.wait_until(lambda: "domain" in p.stdout(), what="the child's first line", procs=[p])
    assert p.stdout().split() == ["domain", str(ros_domain)]
    assert "to stderr" in p.stderr()
    rc, elapsed = p.stop(signal.SIGTERM, timeout=0.5)
    assert rc == -signal.SIGKILL and elapsed >= 0.5


def test_wait_fails_fast_with_the_log_when_a_process_exits(procs):
    p = procs.start([sys.executable, "-c", "import sys; print('bye'); sys.exit(3)"], name="quitter")
    with pytest.raises(harness.ProcessExited, match=r"(?s)quitter exited with code 3.*bye"):
        harness.wait_until(lambda: False, timeout=30, procs=[p])


def test_wait_until_times_out_naming_what_it_waited_for():
    with pytest.raises(harness.WaitTimeout, match="the impossible"):
        harness.wait_until(lambda: False, timeout=0.1, what="the impossible")


def test_cpu_seconds_counts_a_busy_child(procs):
    p = procs.start([sys.executable, "-c", "import time\nt=time.process_time()\nwhile time.process_time()-t<0.3: pass\ntime.sleep(60)"])
    harness.wait_until(lambda: p.cpu_seconds() >= 0.3, timeout=30, what="0.3 s of child CPU", procs=[p])


def _gone(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] == "Z"
    except FileNotFoundError:
        return True


def test_children_are_terminated_when_the_test_process_is_killed(procs, tmp_path):
    """A run killed from outside (CI's time limit) must not leave nodes running."""
    script = (
        "import sys, time\n"
        f"sys.path.insert(0, {str(Path(harness.__file__).parent)!r})\n"
        "from pathlib import Path\n"
        "import harness\n"
        f"g = harness.ProcessGroup(Path({str(tmp_path)!r}), 1, Path({str(tmp_path)!r}))\n"
        "p = g.start(['sleep', '600'], name='grandchild')\n"
        "print(p.pid, flush=True)\n"
        "time.sleep(600)\n"
    )
    runner = procs.start([sys.executable, "-c", script], name="runner")
    pid = int(harness.wait_until(lambda: runner.stdout().strip(), what="the grandchild's pid", procs=[runner]))
    assert not _gone(pid)
    runner.stop(signal.SIGKILL)
    harness.wait_until(lambda: _gone(pid), timeout=10, what=f"grandchild {pid} to end after its parent was killed")
