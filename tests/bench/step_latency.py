"""Benchmark of `~/step` in lock-step (not a test): `--calls` calls of `--ticks` ticks each from
an rclpy client in lock-step, as a controller makes them, and the loop's total time and the
call latency distribution (p50, p90, p99, max, calls over 1 s).

`--client kept` (default) calls through one client, as `harness.RosPeer.call` does;
`--client per-call` makes a client for each call, waits until it sees the service and calls
once, as the harness did before: about one call in five then waits 3 s for Fast DDS's next
heartbeat (docs/upstream-rustdds-first-request.md). `--client both` runs one, then the other.

Run it through tests/bench/run.sh (same environment and build as the tests):
    VS_BENCH_SCRIPT=step_latency.py tests/bench/run.sh --calls 400 --client both
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "python"))

import harness  # noqa: E402
import node_support  # noqa: E402
from valve_sim_msgs.srv import Step  # noqa: E402


def call_once(peer: harness.RosPeer, node: harness.ManagedProcess, request: Step.Request, kept: bool) -> float:
    """One `~/step` call; returns its duration in s (client creation included per call)."""
    t0 = time.monotonic()
    if kept:
        r = peer.call(Step, "/valve_sim/step", request, procs=[node])
    else:
        client = peer.node.create_client(Step, "/valve_sim/step")
        try:
            harness.wait_until(client.service_is_ready, what="~/step", interval=0.005, procs=[node])
            r = harness.wait_future(client.call_async(request))
        finally:
            peer.node.destroy_client(client)
    took = time.monotonic() - t0
    assert r.success, r.message
    return took


def run_once(args: argparse.Namespace, kept: bool) -> dict:
    with harness.bench_session() as (group, peer):
        node = node_support.lockstep(group.valve_sim, peer)
        request = Step.Request(command_voltage=5.0, ticks=args.ticks)
        call_once(peer, node, request, kept)  # the first call may meet discovery once
        t0 = time.monotonic()
        took = [call_once(peer, node, request, kept) for _ in range(args.calls)]
        total = time.monotonic() - t0
    s = sorted(took)

    def q(f: float) -> float:
        return s[min(len(s) - 1, int(f * len(s)))]

    return {
        "client": "kept" if kept else "per-call",
        "calls": len(s),
        "total_s": round(total, 3),
        "p50_ms": round(q(0.5) * 1e3, 2),
        "p90_ms": round(q(0.9) * 1e3, 2),
        "p99_ms": round(q(0.99) * 1e3, 2),
        "max_ms": round(s[-1] * 1e3, 2),
        "over_1s": sum(x > 1.0 for x in s),
    }


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--calls", type=int, default=400)
    p.add_argument("--ticks", type=int, default=5)
    p.add_argument("--client", choices=["kept", "per-call", "both"], default="kept")
    args = p.parse_args()
    modes = {"kept": [True], "per-call": [False], "both": [True, False]}[args.client]
    for kept in modes:
        print(json.dumps(run_once(args, kept)), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
