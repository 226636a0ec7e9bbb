"""A full disk while recording is logged once at ERROR on the console and on /rosout (not only
in /diagnostics), and the node keeps simulating. The node records to a 1 MiB tmpfs (mounted here: needs root; skipped
where mounting is refused), almost filled beforehand so that the disk is full within seconds.
"""

from __future__ import annotations

import signal
import subprocess
from pathlib import Path
from typing import Iterator

import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

import node_support as ns

#: Room left on the tmpfs for the recording: its start (schemas, metadata) fits, a few seconds
#: of a 1 kHz run do not.
ROOM = 96 * 1024

ROSOUT_QOS = QoSProfile(
    depth=1000,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


@pytest.fixture
def tiny_disk(tmp_path: Path) -> Iterator[Path]:
    """A 1 MiB tmpfs with ROOM bytes free."""
    mnt = tmp_path / "tiny"
    mnt.mkdir()
    r = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mnt)], capture_output=True, text=True)
    if r.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs: {r.stderr.strip() or r.returncode}")
    try:
        (mnt / "filler").write_bytes(b"\0" * (1024 * 1024 - ROOM))
        (mnt / "recordings").mkdir()
        yield mnt / "recordings"
    finally:
        subprocess.run(["umount", "-l", str(mnt)], check=False)


def test_a_full_disk_is_logged_once_at_error_on_stderr_and_rosout(procs, ros, tiny_disk):
    from diagnostic_msgs.msg import DiagnosticArray
    from rcl_interfaces.msg import Log

    rosout = ros.subscribe("/rosout", Log, ROSOUT_QOS)
    node = procs.valve_sim("--ros-args", "-p", f"record_dir:={tiny_disk}")
    states = ros.subscribe("/state", ns.ValveState)
    diags = ros.subscribe("/diagnostics", DiagnosticArray)
    ros.wait_matched(states, procs=[node])
    ros.wait_matched(diags, procs=[node])

    def full_disk(m) -> bool:
        return m.level == Log.ERROR and "recording" in m.msg and "write failed" in m.msg

    def recording_error(a) -> bool:
        return ns.diag_status(a, "recording")[0] == 2

    err = rosout.wait_for(full_disk, timeout=60, procs=[node])
    assert "No space left on device" in err.msg, err.msg
    # Still simulating after the failure.
    first = states.wait_for(procs=[node]).tick
    states.wait_for(lambda s: s.tick > first + 500, procs=[node])
    # The error must not repeat: two more of the node's status periods that still report it,
    # and 1.5 s of ticks (three flush intervals of the recorder), pass after the first.
    diags.wait_for(recording_error, procs=[node])
    diags.wait_for(recording_error, start=len(diags) + 1, procs=[node])
    states.wait_for(lambda s: s.tick > first + 1500, procs=[node])
    node.stop_cleanly(signal.SIGTERM)

    assert sum(1 for r in rosout.messages if full_disk(r)) == 1, [r.msg for r in rosout.messages]
    console = [line for line in node.stderr().splitlines() if "write failed" in line]
    assert len(console) == 1 and console[0].startswith("[ERROR]"), node.log()

    files = sorted(tiny_disk.glob("valve_sim_*.mcap"))
    assert len(files) == 1, files
    got, error = ns.decode_readable_part(files[0])
    assert error is not None
    ticks = [d.tick for t, _m, d in got if t == "/state"]
    assert len(ticks) > 100 and ticks == list(range(1, len(ticks) + 1))
