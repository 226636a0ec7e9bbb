#!/usr/bin/env bash
# The project's test command (CI runs it through .ci/run): sets up the cached test environment
# (tests/setup_env.sh), checks formatting and lints, builds the release binary, runs the Rust
# tests and then the pytest suite against the real binary with a real rclpy peer.
#
#   tests/run.sh                    everything, as CI runs it
#   tests/run.sh --quick [ARGS]     skip fmt, clippy, doc and cargo test: build, then pytest ARGS
#   tests/run.sh --debug ...        test a debug build (faster to build, slower to run)
#   tests/run.sh ... -k lockstep    any other argument goes to pytest
#
# Exits non-zero if any step fails; pytest collecting no test counts as a failure.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TERM_COLOR=${CARGO_TERM_COLOR:-never}

quick=0
pytest_args=()
for arg in "$@"; do
    case $arg in
    --quick) quick=1 ;;
    --debug) export VALVE_SIM_PROFILE=debug ;;
    *) pytest_args+=("$arg") ;;
    esac
done
# shellcheck source=tests/setup_env.sh
. tests/setup_env.sh
vs_paths
profile_flag=()
[ "${VALVE_SIM_PROFILE:-release}" = release ] && profile_flag=(--release)

steps=()
t_start=$SECONDS
failed=0
pytest_line=""

# step NAME CMD...: runs CMD (errexit on, in a subshell), records its status and duration in
# `steps` and its exit code in `rc`. Never call it in a condition: that would turn errexit off.
rc=0
step() {
    local name=$1 t0=$SECONDS
    shift
    printf '\n==== %s: %s\n' "$name" "$*"
    set +e
    (
        set -e
        "$@"
    )
    rc=$?
    set -e
    local status=ok
    if [ $rc -ne 0 ]; then
        status="FAILED (exit $rc)"
        failed=1
    fi
    steps+=("$(printf '%-12s %-18s %5ss' "$name" "$status" $((SECONDS - t0)))")
}
skip() { steps+=("$(printf '%-12s %-18s' "$1" "skipped: $2")"); }

run_pytest() {
    local log=$VALVE_SIM_CACHE/pytest-last.log rc
    set +e
    # Each test has its own limit (pytest.ini); this one bounds the whole suite inside CI's 90 min.
    timeout -k 30 "${VALVE_SIM_PYTEST_BUDGET:-2400}" \
        env "${VS_ENV[@]}" "$VALVE_SIM_VENV/bin/python" -m pytest tests/python "${pytest_args[@]}" 2>&1 | tee "$log"
    rc=${PIPESTATUS[0]}
    set -e
    if [ "$rc" -eq 124 ] || [ "$rc" -eq 137 ]; then
        echo "pytest ran past VALVE_SIM_PYTEST_BUDGET=${VALVE_SIM_PYTEST_BUDGET:-2400} s and was stopped" >&2
    fi
    pytest_line=$(grep -E '^=+ .*(passed|failed|error|no tests ran).* =+$' "$log" | tail -n 1 || true)
    if [ "$rc" -eq 5 ]; then
        echo "pytest collected no tests: that is a failure here" >&2
    fi
    return "$rc"
}

env_ok=0
step venv vs_setup_venv
if [ $rc = 0 ]; then step links vs_setup_links; fi
if [ $rc = 0 ]; then step msgs vs_setup_msgs; fi
# Not a step of its own: it must change VS_ENV in this shell, and it never fails.
if [ $rc = 0 ]; then vs_setup_launch; fi
if [ $rc = 0 ]; then env_ok=1; fi
[ $env_ok = 1 ] || skip environment "see the error above"

if [ $quick = 0 ]; then
    step fmt cargo fmt --all -- --check
    step clippy cargo clippy --locked --all-targets -- -D warnings
    # The crate docs (README included) build without a broken or private link.
    step doc env RUSTDOCFLAGS="-D warnings" cargo doc --locked --no-deps
else
    skip fmt --quick
    skip clippy --quick
    skip doc --quick
fi
# --all-targets: one feature resolution (dev-dependencies included) for the binary and the
# tests, so `cargo test` reuses every dependency instead of rebuilding half of them.
step build cargo build --locked --all-targets "${profile_flag[@]}"
bin_ok=$((rc == 0))
if [ $quick = 0 ]; then
    step cargo-test cargo test --locked --no-fail-fast "${profile_flag[@]}"
else
    skip cargo-test --quick
fi
if [ $env_ok = 1 ] && [ $bin_ok = 1 ]; then
    step pytest run_pytest
else
    skip pytest "no environment or no binary"
    failed=1
fi

printf '\n==== summary (%ss in all)\n' $((SECONDS - t_start))
printf '  %s\n' "${steps[@]}"
if [ $failed = 0 ]; then
    echo "tests/run.sh: every step passed"
else
    echo "tests/run.sh: FAILED"
fi
[ -z "$pytest_line" ] || echo "$pytest_line"
exit $failed
