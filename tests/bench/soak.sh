#!/usr/bin/env bash
# Soak benchmark of a recording terminal's memory (not run by tests/run.sh): tests/bench/run.sh's
# environment and build, tests/bench/soak.py instead of node_bench.py. Arguments go to it, e.g.
#   tests/bench/soak.sh --duration 3600
exec env VS_BENCH_SCRIPT=soak.py "$(dirname "$0")/run.sh" "$@"
