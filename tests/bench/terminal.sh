#!/usr/bin/env bash
# Benchmark of the valve terminal (not run by tests/run.sh): tests/bench/run.sh's environment
# and build, tests/bench/terminal_bench.py instead of node_bench.py. Arguments go to it, e.g.
#   tests/bench/terminal.sh --duration 60
exec env VS_BENCH_SCRIPT=terminal_bench.py "$(dirname "$0")/run.sh" "$@"
