"""Soak benchmark of a recording terminal (not a test): does the node's memory stay flat over a
long run?

For each mode of `--modes` it runs one node serving `--valves` valves (default 10) at `--rate`
Hz, recording (`record:=true`), with an rclpy client subscribed to `states` reliably (it
counts the messages and keeps none), for `--duration` s (default 3600), and samples the
node's VmRSS (/proc/PID/status) every `--sample` s. Modes:
- `split`: `record_max_duration:=--split-duration` (default 60 s): the recorder's summary (a
  chunk index per 0.5 s chunk, the statistics) is bounded by one file;
- `one-file`: no splitting, one ever-growing file (its summary grows with the run).
It prints every sample as it is taken, then per mode: RSS after the first minute and at the
end, the growth in between, the least-squares slope after the first minute (MiB/min), the
files written and their bytes, and `valve_sim replay`'s verdict on the recording (the
directory of a split run). Goal: with splitting, the growth after the first minute within
5 MiB over an hour.

Run through tests/bench/soak.sh (the tests' environment, release build):
    tests/bench/soak.sh                          # one hour per mode
    tests/bench/soak.sh --duration 300 --sample 5 # a five-minute look
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python"))

import harness  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from valve_sim_msgs.msg import ValveStateArray  # noqa: E402

from terminal_bench import report, rss_mib  # noqa: E402

MODES = {"split": True, "one-file": False}


def slope_per_min(samples: list[tuple[float, float]]) -> float:
    """Least-squares slope of (t s, rss MiB), MiB per minute (NaN with fewer than 2 samples)."""
    if len(samples) < 2:
        return float("nan")
    n = len(samples)
    mt = sum(t for t, _ in samples) / n
    mr = sum(r for _, r in samples) / n
    var = sum((t - mt) ** 2 for t, _ in samples)
    return 60 * sum((t - mt) * (r - mr) for t, r in samples) / var if var else float("nan")


def soak(args: argparse.Namespace, mode: str) -> dict:
    lease = harness.DomainLease()
    peer = None
    names = [f"v{i:02d}" for i in range(args.valves)]
    split = ["-p", f"record_max_duration:={args.split_duration:g}"] if MODES[mode] else []
    with tempfile.TemporaryDirectory(prefix="valve_sim_soak_") as tmp:
        work = Path(tmp)
        group = harness.ProcessGroup(work, lease.domain_id, work)
        received = [0]
        try:
            node = group.valve_sim(
                "--ros-args", "-p", f"valves:=[{','.join(names)}]", "-p", f"rate_hz:={args.rate:g}",
                "-p", "record:=true", *split,
            )  # fmt: skip
            peer = harness.RosPeer(lease.domain_id, "valve_sim_soak")
            qos = QoSProfile(depth=max(100, int(args.rate)), reliability=ReliabilityPolicy.RELIABLE)

            def count(_msg: ValveStateArray) -> None:
                received[0] += 1

            sub = peer.node.create_subscription(ValveStateArray, "/states", count, qos)
            harness.wait_until(lambda: received[0] > 0, timeout=60, what="the first states", procs=[node])
            t0 = time.monotonic()
            samples: list[tuple[float, float]] = []
            while True:
                t = time.monotonic() - t0
                node.check_running()
                samples.append((t, rss_mib(node.pid)))
                print(f"{mode}: t = {t:7.1f} s  VmRSS = {samples[-1][1]:7.2f} MiB  states = {received[0]}", flush=True)
                if t >= args.duration:
                    break
                time.sleep(min(args.sample, max(0.0, args.duration - t)))
            peak = rss_mib(node.pid, "VmHWM")
            peer.node.destroy_subscription(sub)
            node.stop_cleanly()
            files = sorted((work / "recordings").rglob("*.mcap"))
            target = files[0].parent if MODES[mode] and files else (files[0] if files else work)
            verdict = subprocess.run(
                [harness.valve_sim_bin(), "replay", str(target)], capture_output=True, text=True, timeout=3600
            )
        finally:
            if peer is not None:
                peer.close()
            group.stop_all()
            lease.release()
        after = [(t, r) for t, r in samples if t >= 60.0]
        first_minute = after[0][1] if after else float("nan")
        return {
            "mode": mode,
            "valves": args.valves,
            "rate_hz": args.rate,
            "duration_s": samples[-1][0],
            "states_received": received[0],
            "rss_start_mib": samples[0][1],
            "rss_after_first_minute_mib": first_minute,
            "rss_end_mib": samples[-1][1],
            "growth_after_first_minute_mib": samples[-1][1] - first_minute,
            "slope_after_first_minute_mib_per_min": slope_per_min(after),
            "rss_peak_mib": peak,
            "files": len(files),
            "bytes": sum(f.stat().st_size for f in files),
            "replay_exit_code": verdict.returncode,
            "replay": (verdict.stdout.strip().splitlines() or [verdict.stderr.strip()])[-1],
        }


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=3600.0, help="seconds per mode (default 3600)")
    ap.add_argument("--sample", type=float, default=10.0, help="seconds between RSS samples (default 10)")
    ap.add_argument("--valves", type=int, default=10, help="valves of the terminal (default 10)")
    ap.add_argument("--rate", type=float, default=1000.0, help="rate_hz (default 1000)")
    ap.add_argument("--split-duration", type=float, default=60.0, help="record_max_duration of `split`, s (default 60)")
    ap.add_argument("--modes", default="split,one-file", help="comma separated, of: " + ", ".join(MODES))
    ap.add_argument("--json", type=Path, help="also write the results as JSON here")
    args = ap.parse_args()
    results = [soak(args, m) for m in args.modes.split(",")]
    report(results, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
