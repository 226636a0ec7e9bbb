"""Benchmark of the node's shutdown (not a test): the time from SIGINT (or SIGTERM) to the
node's exit, over `--runs` runs of each binary, the binaries taking turns (old, new, old, new,
...) so that a machine busy with something else weighs on each alike.

Each run starts the node (recording, as by default, unless `--no-record`) on a private ROS
domain with an rclpy peer subscribed to `/state`, waits until the peer has `--ticks` states,
then `--up` s more, sends the signal and times the exit. It prints, per binary, the p50, p90
and max of those times (and min and mean), and the runs whose exit code was not 0.

Run it through tests/bench/run.sh (same environment and build as the tests); `--bin
LABEL=PATH` (repeatable) compares builds, the default is $VALVE_SIM_BIN:
    VS_BENCH_SCRIPT=sigint_latency.py tests/bench/run.sh --runs 10 \\
        --bin old=/path/to/old/valve_sim --bin new=target/release/valve_sim
"""

from __future__ import annotations

import argparse
import json
import os
import select
import signal
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python"))

import harness  # noqa: E402
from valve_sim_msgs.msg import ValveState  # noqa: E402


def percentile(values: list[float], q: float) -> float:
    """Nearest-rank percentile (q in 0..100) of a non-empty list."""
    s = sorted(values)
    return s[min(len(s) - 1, max(0, round(q / 100 * len(s) + 0.5) - 1))]


def signal_and_time(node: harness.ManagedProcess, sig: int, timeout: float = 10.0) -> tuple[int, float]:
    """Sends `sig`; returns (exit code, seconds from the signal to the exit). Timed on a pidfd,
    which becomes readable the moment the process exits (`Popen.wait(timeout)` polls every up
    to 50 ms, which would be most of the figure)."""
    pidfd = os.pidfd_open(node.pid)
    try:
        t0 = time.monotonic()
        node.send_signal(sig)
        exited = select.select([pidfd], [], [], timeout)[0]
        took = time.monotonic() - t0
    finally:
        os.close(pidfd)
    if not exited:
        return node.stop(signal.SIGKILL)[0], took
    return node.wait(1.0), took


def one_run(binary: str, args: argparse.Namespace) -> tuple[int, float]:
    """Starts `binary`, lets it run, signals it; returns (exit code, seconds to the exit)."""
    with harness.bench_session() as (group, peer):
        ros_args = ["--ros-args", "-p", "record:=false"] if args.no_record else []
        node = group.start([binary, *ros_args], name="valve_sim")
        peer.subscribe("/state", ValveState).wait_for_count(args.ticks, timeout=60, procs=[node])
        time.sleep(args.up)  # a bench, not a test: how long the node has run before the signal
        return signal_and_time(node, getattr(signal, args.signal))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--runs", type=int, default=10, help="runs of each binary")
    ap.add_argument("--bin", action="append", default=[], metavar="LABEL=PATH", help="a binary to time (repeatable)")
    ap.add_argument("--signal", default="SIGINT", choices=["SIGINT", "SIGTERM"])
    ap.add_argument("--ticks", type=int, default=100, help="states the peer receives before the wait")
    ap.add_argument("--up", type=float, default=1.0, help="s the node runs after that, before the signal")
    ap.add_argument("--no-record", action="store_true", help="run the node with record:=false")
    ap.add_argument("--json", action="store_true", help="print the result as JSON")
    args = ap.parse_args()
    bins = [b.split("=", 1) if "=" in b else [b, b] for b in args.bin] or [["valve_sim", harness.valve_sim_bin()]]
    bins = [[label, str(Path(path).resolve())] for label, path in bins]  # the node runs in a temporary dir

    times: dict[str, list[float]] = {label: [] for label, _ in bins}
    failed: dict[str, list[int]] = {label: [] for label, _ in bins}
    for i in range(args.runs):
        for label, path in bins:
            code, took = one_run(path, args)
            times[label].append(took)
            if code != 0:
                failed[label].append(code)
            print(f"run {i + 1}/{args.runs} {label}: exit {code} after {took * 1e3:.0f} ms", file=sys.stderr)

    result = {
        label: {
            "runs": len(t),
            "p50_ms": percentile(t, 50) * 1e3,
            "p90_ms": percentile(t, 90) * 1e3,
            "max_ms": max(t) * 1e3,
            "min_ms": min(t) * 1e3,
            "mean_ms": statistics.fmean(t) * 1e3,
            "nonzero_exits": failed[label],
        }
        for label, t in times.items()
    }
    if args.json:
        print(json.dumps(result, indent=2))
        return
    record = "record:=false" if args.no_record else "recording"
    print(f"{args.signal} to exit, {args.runs} runs each, {record}, signal {args.up} s after {args.ticks} states:")
    for label, r in result.items():
        print(
            f"  {label:>10}: p50 {r['p50_ms']:7.1f} ms  p90 {r['p90_ms']:7.1f} ms  max {r['max_ms']:7.1f} ms"
            f"  (min {r['min_ms']:.1f}, mean {r['mean_ms']:.1f}; non-zero exits: {r['nonzero_exits'] or 'none'})"
        )


if __name__ == "__main__":
    main()
