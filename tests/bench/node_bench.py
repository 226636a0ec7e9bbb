"""Benchmark of the running node (not a test): tick timing, missed ticks, CPU, latency.

Runs the real valve_sim binary at `--rate` Hz for `--duration` s (after a warm-up) with an
rclpy client on a private ROS domain, and reports:
- tick-period jitter: |stamp[i] - stamp[i-1] - period| of the received `state` header stamps
  (p50, p99, max), and the same for the client's receive times (this adds DDS and Python);
- the loop's own tick-start lateness (start - deadline) from its once-a-second /diagnostics
  windows: the median of the per-second p50s, and the largest per-second p99 and max;
- missed ticks: gaps in `state.tick` (a tick the client never saw) and stamp intervals longer
  than 1.5 periods (a deadline the loop did not meet), plus the node's own /diagnostics;
- the node's CPU use over the measured window, from /proc/<pid>/stat utime + stime;
- command-to-state latency: the client publishes a new `command_voltage` every
  `--command-interval` s and times the first `state` whose command_voltage equals it.

Goals: p99 jitter <= 100 us, no missed ticks, CPU <= 5 % of a core, median latency
<= 2 ms; recording adds at most 10 % CPU. `--record both` measures with
`record:=false` and then `record:=true` and prints the comparison.

Run it through tests/bench/run.sh (same environment as the tests):
    tests/bench/run.sh --duration 60 --record both
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python"))

import harness  # noqa: E402
import node_support  # noqa: E402
from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from rclpy.qos import QoSProfile  # noqa: E402
from std_msgs.msg import Float64  # noqa: E402
from valve_sim_msgs.msg import ValveState  # noqa: E402


def percentile(values: list[float], q: float) -> float:
    """Nearest-rank percentile (q in 0..100) of a non-empty list."""
    s = sorted(values)
    return s[min(len(s) - 1, max(0, round(q / 100 * len(s) + 0.5) - 1))]


def summary_us(values_s: list[float]) -> dict[str, float]:
    if not values_s:
        return {"n": 0}
    us = [v * 1e6 for v in values_s]
    return {"n": len(us), "p50_us": percentile(us, 50), "p99_us": percentile(us, 99), "max_us": max(us)}


@dataclass
class Result:
    record: bool
    rate_hz: float
    duration_s: float
    states: int
    stamp_jitter: dict
    receive_jitter: dict
    tick_gaps: int
    ticks_missing: int
    late_intervals: int
    cpu_percent: float
    loop_cpu_percent: float
    latency: dict
    commands: int
    commands_unanswered: int
    client_cpu_percent: float
    loop_lateness: dict
    load_average: list
    diagnostics: dict


def thread_cpu_seconds(pid: int, comm: str) -> float:
    """utime + stime of the process's threads named `comm` (0 when none), from /proc."""
    total = 0.0
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            if (task / "comm").read_text().strip() == comm:
                stat = (task / "stat").read_text()  # this thread's own; /proc/<tid>/stat is the process's
                fields = stat[stat.rindex(")") + 2 :].split()
                total += (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")
        except OSError:  # the thread exited
            pass
    return total


def stamp_s(m: ValveState) -> float:
    return m.header.stamp.sec + m.header.stamp.nanosec * 1e-9


LOOP_THREAD = "valve_sim real-"  # the real-time loop thread (its name as /proc truncates it)


def run_once(args: argparse.Namespace, record: bool) -> Result:
    lease = harness.DomainLease()
    peer = None
    with tempfile.TemporaryDirectory(prefix="valve_sim_bench_") as tmp:
        tmp = Path(tmp)
        group = harness.ProcessGroup(tmp, lease.domain_id, tmp)
        try:
            node_args = ["--ros-args", "-p", f"rate_hz:={args.rate:g}", "-p", f"record:={'true' if record else 'false'}"]
            node = group.valve_sim(*node_args, *args.node_arg)
            peer = harness.RosPeer(lease.domain_id, "valve_sim_bench")
            ns = args.namespace.rstrip("/")
            deep = QoSProfile(depth=max(100, int(args.rate)))  # reliable; room for a second of ticks
            states = peer.subscribe(f"{ns}/state", ValveState, deep)
            diags = peer.subscribe("/diagnostics", DiagnosticArray)
            cmd_pub = peer.publisher(f"{ns}/command_voltage", Float64)
            peer.wait_matched(states, timeout=30, procs=[node])
            peer.wait_matched(cmd_pub, timeout=30, procs=[node])
            states.wait_for_count(1, timeout=30, procs=[node])
            time.sleep(args.warmup)

            first = len(states)
            cpu0, t0, me0 = node.cpu_seconds(), time.monotonic(), time.process_time()
            loop0 = thread_cpu_seconds(node.pid, LOOP_THREAD)
            commands: list[tuple[int, float]] = []  # (publish monotonic ns, value)
            k = 0
            end = t0 + args.duration
            next_cmd = t0
            while time.monotonic() < end:
                node.check_running()
                now = time.monotonic()
                if now >= next_cmd:
                    k += 1
                    value = 5.0 + (1 if k % 2 else -1) * (0.5 + (k % 1000) * 1e-4)  # always new
                    commands.append((time.monotonic_ns(), value))
                    cmd_pub.publish(Float64(data=value))
                    next_cmd += args.command_interval
                time.sleep(min(0.01, max(0.0, next_cmd - time.monotonic())))
            cpu1, t1, me1 = node.cpu_seconds(), time.monotonic(), time.process_time()
            loop1 = thread_cpu_seconds(node.pid, LOOP_THREAD)
            load = list(os.getloadavg())
            time.sleep(0.5)  # the answer to the last command
            received = states.received[first:]
            diag_msgs = diags.messages
            # The windows that closed inside the measured interval.
            diag_window = [r.msg for r in diags.received if t0 * 1e9 + 1e9 < r.monotonic_ns <= t1 * 1e9]
            if node.returncode is not None:
                raise harness.ProcessExited(f"the node exited during the run\n{node.log()}")
        finally:
            if peer is not None:
                peer.close()
            group.stop_all()
            lease.release()

    window = [r for r in received if r.monotonic_ns <= t1 * 1e9]
    period = 1.0 / args.rate
    stamps = [stamp_s(r.msg) for r in window]
    recv = [r.monotonic_ns * 1e-9 for r in window]
    stamp_dev = [abs(b - a - period) for a, b in zip(stamps, stamps[1:])]
    recv_dev = [abs(b - a - period) for a, b in zip(recv, recv[1:])]
    ticks = [r.msg.tick for r in window]
    gaps = [b - a - 1 for a, b in zip(ticks, ticks[1:]) if b - a != 1]
    late = sum(1 for a, b in zip(stamps, stamps[1:]) if b - a > 1.5 * period)

    latencies, unanswered, i = [], 0, 0
    for t_pub, value in commands:  # both in time order: one pass over the states
        while i < len(received) and received[i].monotonic_ns < t_pub:
            i += 1
        hit = next((r for r in itertools.islice(received, i, None) if r.msg.command_voltage == value), None)
        if hit is None:
            unanswered += 1
        else:
            latencies.append((hit.monotonic_ns - t_pub) * 1e-9)

    windows = [node_support.diag_status(m, "real-time loop")[2] for m in diag_window]
    windows = [w for w in windows if "jitter_p99_us" in w]
    loop_lateness = (
        {
            "windows": len(windows),
            "p50_us_median": percentile([float(w["jitter_p50_us"]) for w in windows], 50),
            "p99_us_median": percentile([float(w["jitter_p99_us"]) for w in windows], 50),
            "p99_us_max": max(float(w["jitter_p99_us"]) for w in windows),
            "max_us": max(float(w["jitter_max_us"]) for w in windows),
        }
        if windows
        else {"windows": 0}
    )
    last_diag = {}
    if diag_msgs:
        for status in diag_msgs[-1].status:
            level = int.from_bytes(status.level, "little") if isinstance(status.level, bytes) else int(status.level)
            last_diag[status.name] = {"level": level, "message": status.message, **{kv.key: kv.value for kv in status.values}}
    return Result(
        record=record,
        rate_hz=args.rate,
        duration_s=t1 - t0,
        states=len(window),
        stamp_jitter=summary_us(stamp_dev),
        receive_jitter=summary_us(recv_dev),
        tick_gaps=len(gaps),
        ticks_missing=sum(g for g in gaps if g > 0),
        late_intervals=late,
        cpu_percent=100.0 * (cpu1 - cpu0) / (t1 - t0),
        loop_cpu_percent=100.0 * (loop1 - loop0) / (t1 - t0),
        latency=summary_us(latencies),
        commands=len(commands),
        commands_unanswered=unanswered,
        client_cpu_percent=100.0 * (me1 - me0) / (t1 - t0),
        loop_lateness=loop_lateness,
        load_average=load,
        diagnostics=last_diag,
    )


def fmt_jitter(j: dict) -> str:
    if not j.get("n"):
        return "no data"
    return f"p50 {j['p50_us']:.1f} us, p99 {j['p99_us']:.1f} us, max {j['max_us']:.1f} us (n={j['n']})"


def report(r: Result) -> str:
    lines = [
        f"== valve_sim at {r.rate_hz:g} Hz, record:={'true' if r.record else 'false'}, {r.duration_s:.1f} s measured",
        f"states received        {r.states} (expected about {r.rate_hz * r.duration_s:.0f})",
        f"tick jitter (stamps)   {fmt_jitter(r.stamp_jitter)}",
        f"tick jitter (receive)  {fmt_jitter(r.receive_jitter)}",
        "loop lateness (node)   "
        + (
            f"p50 {r.loop_lateness['p50_us_median']:.0f} us and p99 {r.loop_lateness['p99_us_median']:.0f} us (median of seconds), "
            f"p99 {r.loop_lateness['p99_us_max']:.0f} us and max {r.loop_lateness['max_us']:.0f} us (worst second), "
            f"{r.loop_lateness['windows']} s"
            if r.loop_lateness.get("windows")
            else "no /diagnostics window"
        ),
        f"missed ticks           {r.ticks_missing} in {r.tick_gaps} gaps of state.tick; "
        f"{r.late_intervals} stamp intervals > 1.5 periods",
        f"node CPU               {r.cpu_percent:.2f} % of one core "
        f"(the loop thread: {r.loop_cpu_percent:.2f} %; the rclpy client: {r.client_cpu_percent:.1f} %; "
        f"load average {r.load_average[0]:.2f} on {os.cpu_count()} cores)",
        f"command -> state       {fmt_jitter(r.latency).replace('p50', 'median')}; "
        f"{r.commands_unanswered} of {r.commands} commands never seen in state",
    ]
    for name, values in r.diagnostics.items():
        lines.append(f"/diagnostics {name}: " + ", ".join(f"{k}={v}" for k, v in values.items()))
    return "\n".join(lines)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--duration", type=float, default=60.0, help="measured seconds (default 60)")
    ap.add_argument("--rate", type=float, default=1000.0, help="rate_hz of the node (default 1000)")
    ap.add_argument("--warmup", type=float, default=2.0, help="seconds after the first state before measuring")
    ap.add_argument("--record", choices=["on", "off", "both"], default="off", help="record:=true / false / each in turn")
    ap.add_argument("--command-interval", type=float, default=0.1, help="seconds between latency probes")
    ap.add_argument("--namespace", default="/", help="namespace the node runs in (with --node-arg -r --node-arg __ns:=...)")
    ap.add_argument("--node-arg", action="append", default=[], help="extra argument for the node (repeatable)")
    ap.add_argument("--json", type=Path, help="also write the results as JSON here")
    args = ap.parse_args()

    modes = {"on": [True], "off": [False], "both": [False, True]}[args.record]
    results = []
    for record in modes:
        r = run_once(args, record)
        results.append(r)
        print(report(r), flush=True)
    if len(results) == 2:
        off, on = results
        extra = 100.0 * (on.cpu_percent - off.cpu_percent) / off.cpu_percent if off.cpu_percent else float("nan")
        print(f"== recording adds {on.cpu_percent - off.cpu_percent:.2f} points of CPU ({extra:+.1f} % of the node's CPU without it)")
    if args.json:
        args.json.write_text(json.dumps([asdict(r) for r in results], indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
