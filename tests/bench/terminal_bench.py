"""Benchmark of the valve terminal (not a test): one node serving N valves against N
single-valve processes side by side.

For each N of `--valves` (default 1, 10, 40) it runs one node with `valves:=[v00, ...]` at
`--rate` Hz (series flow model, no recording) for `--duration` s after a warm-up, with an rclpy
client subscribed to `states`, and reports:
- missed ticks: gaps in `states[0].tick` seen by the client, and the node's own `missed_ticks`
  and `late_ticks` from /diagnostics over the window;
- tick-start lateness (jitter) from the node's once-a-second /diagnostics windows: the median
  of the per-second p99s and the largest per-second p99 and max; the longest tick computation
  (`max_step_us`, the whole terminal's model step);
- CPU of the node (utime + stime over the window, % of one core) and of its loop thread, and
  the loop thread's page faults and context switches over the window;
- RSS of the node at the end (VmRSS) and its peak over the run (VmHWM), and the per-second p99
  lateness of every window (to find the worst second).
With `--states-reliability best_effort` the client subscribes to `states` best effort (what
`qos_profile_sensor_data` does): rustdds then keeps only the writer's keep-last depth instead of
every sample of the last cache cleaning period (docs/performance.md, "Where the memory goes").
Then the marginal cost per valve (CPU and step time between the smallest and the largest N).
With `--singles K` (default 40) it also runs K single-valve processes side by side (the way
without a terminal: each its own participant and threads, nobody subscribed) and reports their summed CPU and RSS.

With `--position-pairs K` the first 2 K valves of each terminal are K muscle-pair joints in
position mode (`joints`, `<joint>.control: position`): the servos and pressure loops of a
pneumatic arm; goals as without.

Goals: 40 valves, 0 missed ticks over 60 s, p99 jitter <= 100 us, CPU <= 35 % of a
core, RSS <= 64 MiB. Run through tests/bench/terminal.sh (same environment as the tests):
    tests/bench/terminal.sh --duration 60
    tests/bench/terminal.sh --duration 3 --valves 1,4 --singles 4      # a smoke run
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python"))

import harness  # noqa: E402
import node_support  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from valve_sim_msgs.msg import ValveStateArray  # noqa: E402

from node_bench import LOOP_THREAD, percentile, thread_cpu_seconds  # noqa: E402


def rss_mib(pid: int, field: str = "VmRSS") -> float:
    """`field` of /proc/PID/status (VmRSS: now; VmHWM: the peak), MiB."""
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith(f"{field}:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def thread_counters(pid: int, comm: str) -> dict[str, int]:
    """Page faults and context switches of the process's threads named `comm`, from /proc: a
    loop thread that stalls without faulting or being switched out was stopped from outside."""
    total = {"minflt": 0, "majflt": 0, "voluntary_ctxt_switches": 0, "nonvoluntary_ctxt_switches": 0}
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            if (task / "comm").read_text().strip() != comm:
                continue
            stat = (task / "stat").read_text()
            fields = stat[stat.rindex(")") + 2 :].split()
            total["minflt"] += int(fields[7])
            total["majflt"] += int(fields[9])
            for line in (task / "status").read_text().splitlines():
                key, _, value = line.partition(":")
                if key in total:
                    total[key] += int(value)
        except OSError:  # the thread exited
            pass
    return total


def loop_windows(diags: list, t0: float, t1: float) -> list[dict]:
    """The `real-time loop` values of the /diagnostics windows that closed inside [t0 + 1, t1]."""
    msgs = [r.msg for r in diags if t0 * 1e9 + 1e9 < r.monotonic_ns <= t1 * 1e9]
    values = [node_support.diag_status(m, "real-time loop")[2] for m in msgs]
    return [v for v in values if "jitter_p99_us" in v]


def position_pairs(tmp: Path, names: list[str], pairs: int) -> list[str]:
    """The node arguments that make the first 2 `pairs` valves muscle-pair joints `j00`, ...
    in position mode (each servo holding its rest position: it runs every tick all the same)."""
    pairs = min(pairs, len(names) // 2)
    if pairs == 0:
        return []
    joints = [f"j{i:02d}" for i in range(pairs)]
    params: dict = {"joints": joints}
    for i, j in enumerate(joints):
        flexor, extensor = names[2 * i], names[2 * i + 1]
        params[j] = {"actuator": "muscle_pair", "valves": [flexor, extensor], "control": "position"}
        for v in (flexor, extensor):
            params[v] = {"chambers": 1}
    path = tmp / "position_pairs.yaml"
    path.write_text(json.dumps({"/**": {"ros__parameters": params}}))
    return ["--params-file", str(path)]


def terminal_run(args: argparse.Namespace, n: int) -> dict:
    """One node serving `n` valves, a client on `states`."""
    lease = harness.DomainLease()
    peer = None
    names = [f"v{i:02d}" for i in range(n)]
    with tempfile.TemporaryDirectory(prefix="valve_sim_terminal_bench_") as tmp:
        group = harness.ProcessGroup(Path(tmp), lease.domain_id, Path(tmp))
        try:
            node = group.valve_sim(
                "--ros-args", "-p", f"valves:=[{','.join(names)}]", "-p", f"rate_hz:={args.rate:g}",
                "-p", "record:=false", "-p", "preset:=mpye_5_1_8_hf",
                *position_pairs(Path(tmp), names, args.position_pairs), *args.node_arg,
            )  # fmt: skip
            peer = harness.RosPeer(lease.domain_id, "valve_sim_terminal_bench")
            reliability = ReliabilityPolicy[args.states_reliability.upper()]
            qos = QoSProfile(depth=max(100, int(args.rate)), reliability=reliability)
            states = peer.subscribe("/states", ValveStateArray, qos)
            diags = peer.subscribe("/diagnostics", DiagnosticArray)
            peer.wait_matched(states, timeout=60, procs=[node])
            states.wait_for_count(1, timeout=60, procs=[node])
            time.sleep(args.warmup)
            first = len(states)
            counters0 = thread_counters(node.pid, LOOP_THREAD)
            cpu0, loop0, t0 = node.cpu_seconds(), thread_cpu_seconds(node.pid, LOOP_THREAD), time.monotonic()
            while time.monotonic() < t0 + args.duration:
                node.check_running()
                time.sleep(0.1)
            cpu1, loop1, t1 = node.cpu_seconds(), thread_cpu_seconds(node.pid, LOOP_THREAD), time.monotonic()
            counters1 = thread_counters(node.pid, LOOP_THREAD)
            rss, rss_peak = rss_mib(node.pid), rss_mib(node.pid, "VmHWM")
            time.sleep(1.2)  # the /diagnostics window that closes the run
            received = [r for r in states.received[first:] if r.monotonic_ns <= t1 * 1e9]
            windows = loop_windows(diags.received, t0, t1 + 1.1)
        finally:
            if peer is not None:
                peer.close()
            group.stop_all()
            lease.release()
    ticks = [r.msg.states[0].tick for r in received]
    missed_seen = sum(b - a - 1 for a, b in zip(ticks, ticks[1:]) if b - a > 1)
    first_w, last_w = (windows[0], windows[-1]) if windows else ({}, {})
    return {
        "valves": n,
        "states": len(received),
        "expected_states": round((t1 - t0) * args.rate),
        "ticks_not_seen_by_client": missed_seen,
        "missed_ticks": int(last_w.get("missed_ticks", -1)) - int(first_w.get("missed_ticks", 0)),
        "late_ticks": int(last_w.get("late_ticks", -1)) - int(first_w.get("late_ticks", 0)),
        "jitter_p99_us_median": percentile([float(w["jitter_p99_us"]) for w in windows], 50) if windows else None,
        "jitter_p99_us_max": max((float(w["jitter_p99_us"]) for w in windows), default=None),
        "jitter_max_us": max((float(w["jitter_max_us"]) for w in windows), default=None),
        "max_step_us": max((float(w["max_step_us"]) for w in windows), default=None),
        "cpu_percent": 100 * (cpu1 - cpu0) / (t1 - t0),
        "loop_cpu_percent": 100 * (loop1 - loop0) / (t1 - t0),
        "rss_mib": rss,
        "rss_peak_mib": rss_peak,
        "states_reliability": args.states_reliability,
        "loop_thread": {k: counters1[k] - counters0[k] for k in counters0},
        "jitter_p99_us_per_second": [float(w["jitter_p99_us"]) for w in windows],
        "load_average": list(os.getloadavg()),
    }


def singles_run(args: argparse.Namespace, k: int) -> dict:
    """`k` single-valve processes side by side (the way without a terminal), nobody subscribed."""
    lease = harness.DomainLease()
    with tempfile.TemporaryDirectory(prefix="valve_sim_singles_bench_") as tmp:
        group = harness.ProcessGroup(Path(tmp), lease.domain_id, Path(tmp))
        try:
            nodes = [
                group.valve_sim("--ros-args", "-r", f"__node:=v{i:02d}", "-p", f"rate_hz:={args.rate:g}", "-p", "record:=false")
                for i in range(k)
            ]
            time.sleep(args.warmup + 2.0)  # start-up and discovery of k participants
            cpu0, t0 = sum(p.cpu_seconds() for p in nodes), time.monotonic()
            while time.monotonic() < t0 + args.duration:
                for p in nodes:
                    p.check_running()
                time.sleep(0.1)
            cpu1, t1 = sum(p.cpu_seconds() for p in nodes), time.monotonic()
            rss = sum(rss_mib(p.pid) for p in nodes)
        finally:
            group.stop_all()
            lease.release()
    return {
        "processes": k,
        "cpu_percent": 100 * (cpu1 - cpu0) / (t1 - t0),
        "rss_mib": rss,
        "load_average": list(os.getloadavg()),
    }


def marginal(runs: list[dict]) -> dict:
    """Cost per valve between the smallest and the largest terminal."""
    a, b = runs[0], runs[-1]
    dn = b["valves"] - a["valves"]
    if dn <= 0:
        return {}
    per = {"cpu_percent_per_valve": (b["cpu_percent"] - a["cpu_percent"]) / dn}
    if a["max_step_us"] is not None and b["max_step_us"] is not None:
        per["max_step_us_per_valve"] = (b["max_step_us"] - a["max_step_us"]) / dn
    return per


def report(result: object, path: Path | None) -> None:
    """Prints `result` as JSON, and writes it to `path` too if given."""
    text = json.dumps(result, indent=2)
    print(text)
    if path:
        path.write_text(text + "\n")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=60.0, help="measured seconds per run (default 60)")
    ap.add_argument("--rate", type=float, default=1000.0, help="rate_hz (default 1000)")
    ap.add_argument("--warmup", type=float, default=2.0, help="seconds after the first states before measuring")
    ap.add_argument("--valves", default="1,10,40", help="terminal sizes, comma separated (default 1,10,40)")
    ap.add_argument("--singles", type=int, default=40, help="single-valve processes side by side (0: skip)")
    ap.add_argument(
        "--states-reliability", choices=["reliable", "best_effort"], default="reliable",
        help="the client's subscription to states (default reliable, as rclpy's default QoS)",
    )  # fmt: skip
    ap.add_argument(
        "--position-pairs", type=int, default=0,
        help="make the first 2 K valves of each terminal K muscle-pair joints in position mode (default 0)",
    )  # fmt: skip
    ap.add_argument("--node-arg", action="append", default=[], help="extra argument for the terminal node")
    ap.add_argument("--json", type=Path, help="also write the results as JSON here")
    args = ap.parse_args()
    runs = [terminal_run(args, int(n)) for n in args.valves.split(",")]
    result = {"terminal": runs, "marginal": marginal(runs)}
    if args.singles > 0:
        result["singles"] = singles_run(args, args.singles)
    report(result, args.json)
    return 0


if __name__ == "__main__":
    sys.exit(main())
