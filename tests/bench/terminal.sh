#!/usr/bin/env bash
# Benchmark of the valve terminal (not run by tests/run.sh): same cached environment as the tests,
# release binary. Arguments go to terminal_bench.py, e.g.
#   tests/bench/terminal.sh --duration 60
set -euo pipefail
cd "$(dirname "$0")/../.."
# shellcheck source=tests/setup_env.sh
. tests/setup_env.sh
vs_setup_all
# The same build as tests/run.sh (--all-targets: one feature set, nothing rebuilt twice).
cargo build --locked --all-targets --release
exec env "${VS_ENV[@]}" "$VALVE_SIM_VENV/bin/python" tests/bench/terminal_bench.py "$@"
