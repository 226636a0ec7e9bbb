#!/usr/bin/env bash
# Benchmark of the running node (not run by tests/run.sh): same cached environment as the tests,
# release binary. Arguments go to node_bench.py (or $VS_BENCH_SCRIPT, see terminal.sh), e.g.
#   tests/bench/run.sh --duration 60 --record both
set -euo pipefail
cd "$(dirname "$0")/../.."
# shellcheck source=tests/setup_env.sh
. tests/setup_env.sh
vs_setup_all
# The same build as tests/run.sh (--all-targets: one feature set, nothing rebuilt twice).
cargo build --locked --all-targets --release
exec env "${VS_ENV[@]}" "$VALVE_SIM_VENV/bin/python" "tests/bench/${VS_BENCH_SCRIPT:-node_bench.py}" "$@"
