#!/usr/bin/env bash
# The project's test command (CI runs it through .ci/run): sets up the cached test environment
# (tests/setup_env.sh), checks formatting and lints, builds the release binary, runs the Rust
# tests and then the pytest suite against the real binary with a real rclpy peer (ROS 2 Kilted);
# then the node's topic, parameter and service tests again with a ROS 2 Jazzy rclpy against the
# binary built with `--features jazzy` (steps env-jazzy, build-jazzy, pytest-jazzy).
#
#   tests/run.sh                    everything, as CI runs it
#   tests/run.sh --quick [ARGS]     skip fmt, clippy, doc, cargo test and the Jazzy peer: build,
#                                   then pytest ARGS
#   tests/run.sh --quick --jazzy    the same, then the Jazzy steps too
#   tests/run.sh --jazzy-only ...   only the Jazzy steps (venv, build, pytest-jazzy ARGS)
#   tests/run.sh --debug ...        test a debug build (faster to build, slower to run)
#   tests/run.sh --strict ...       any skipped pytest case fails the run too
#   tests/run.sh ... -k lockstep    any other argument goes to pytest (both peers)
#
# Exits non-zero if any step fails; pytest collecting no test counts as a failure. The summary
# at the end counts the skipped pytest cases of each peer, grouped by the reason pytest gives
# (e.g. the 24 launch-file cases without VALVE_SIM_LAUNCH_GIT, the tests that need root);
# --strict turns any such skip into a failure.
set -euo pipefail
cd "$(dirname "$0")/.."
export CARGO_TERM_COLOR=${CARGO_TERM_COLOR:-never}

quick=0
jazzy=auto
kilted=1
strict=0
pytest_args=()
for arg in "$@"; do
    case $arg in
    --quick) quick=1 ;;
    --jazzy) jazzy=1 ;;
    --jazzy-only) jazzy=1 kilted=0 quick=1 ;;
    --debug) export VALVE_SIM_PROFILE=debug ;;
    --strict) strict=1 ;;
    *) pytest_args+=("$arg") ;;
    esac
done
# shellcheck source=tests/setup_env.sh
. tests/setup_env.sh
vs_paths
profile_flag=()
[ "${VALVE_SIM_PROFILE:-release}" = release ] && profile_flag=(--release)
[ "$jazzy" = auto ] && jazzy=$((quick == 0))
# The pytest files the Jazzy peer runs (the same files as the Kilted run, not copies): the
# node's topics, lock-step and services (test_node_topics.py), its parameters, and the
# interface package built with Jazzy's rosidl, between Jazzy peers and with the node; and the
# FollowJointTrajectory action (control_msgs 5.x: its feedback has no `index`).
VS_JAZZY_TESTS=(tests/python/test_node_topics.py tests/python/test_node_params.py tests/python/test_msgs.py tests/python/test_node_graph.py::test_no_ghost_topics_after_sigint tests/python/test_follow_trajectory.py)

steps=()
t_start=$SECONDS
failed=0
pytest_lines=()
skip_lines=()
skipped=0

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

# run_pytest NAME ENV_ARRAY VENV PATH...: pytest PATH... with pytest_args in the environment
# ${ENV_ARRAY[@]}, logged to $VALVE_SIM_CACHE/NAME-last.log.
run_pytest() {
    local log=$VALVE_SIM_CACHE/$1-last.log rc
    local -n run_env=$2
    local venv=$3
    shift 3
    set +e
    # Each test has its own limit (pytest.ini); this one bounds the whole suite inside CI's 90 min.
    timeout -k 30 "${VALVE_SIM_PYTEST_BUDGET:-2400}" \
        env "${run_env[@]}" "$venv/bin/python" -m pytest "$@" "${pytest_args[@]}" 2>&1 | tee "$log"
    rc=${PIPESTATUS[0]}
    set -e
    if [ "$rc" -eq 124 ] || [ "$rc" -eq 137 ]; then
        echo "pytest ran past VALVE_SIM_PYTEST_BUDGET=${VALVE_SIM_PYTEST_BUDGET:-2400} s and was stopped" >&2
    fi
    if [ "$rc" -eq 5 ]; then
        echo "pytest collected no tests: that is a failure here" >&2
    fi
    return "$rc"
}

# The last summary line of a pytest step's log (a step runs in a subshell: read it afterwards).
pytest_summary() {
    grep -E '^=+ .*(passed|failed|error|skipped|no tests ran).* =+$' "$VALVE_SIM_CACHE/$1-last.log" 2>/dev/null | tail -n 1 || true
}

# pytest_skips NAME: adds the skipped cases of pytest step NAME to `skipped` and one line per
# reason to `skip_lines` ("N  reason", most first), read from its log: the total from the last
# summary line, the reasons from the short summary (`SKIPPED [N] file:line: reason`, which
# pytest.ini's -ra prints, one line per place and reason).
pytest_skips() {
    local log=$VALVE_SIM_CACHE/$1-last.log total listed=0 n reason
    total=$(pytest_summary "$1" | grep -oE '[0-9]+ skipped' | grep -oE '[0-9]+' || true)
    total=${total:-0}
    [ "$total" -gt 0 ] || return 0
    skipped=$((skipped + total))
    skip_lines+=("$1: $total skipped")
    while IFS=$'\t' read -r n reason; do
        [ -n "$n" ] || continue
        listed=$((listed + n))
        skip_lines+=("$(printf '  %4d  %s' "$n" "$reason")")
    done < <(sed -e 's/\x1b\[[0-9;]*m//g' "$log" |
        sed -nE 's/^SKIPPED \[([0-9]+)\] [^ ]+:[0-9]+: (.*)$/\1\t\2/p' |
        awk -F'\t' '{ n[$2] += $1 } END { for (r in n) printf "%d\t%s\n", n[r], r }' | sort -t$'\t' -k1,1nr)
    if [ "$listed" -lt "$total" ]; then
        skip_lines+=("$(printf '  %4d  %s' $((total - listed)) "(no reason in the log: run with pytest's -rs)")")
    fi
}

env_ok=0
jazzy_env_ok=0
if [ $kilted = 1 ]; then
    step venv vs_setup_venv
    if [ $rc = 0 ]; then step links vs_setup_links; fi
    if [ $rc = 0 ]; then step msgs vs_setup_msgs; fi
    # Not a step of its own: it must change VS_ENV in this shell, and it never fails.
    if [ $rc = 0 ]; then vs_setup_launch; fi
    vs_setup_iproute2
    if [ $rc = 0 ]; then env_ok=1; fi
    [ $env_ok = 1 ] || skip environment "see the error above"
fi
if [ $jazzy = 1 ]; then
    step env-jazzy vs_setup_jazzy
    jazzy_env_ok=$((rc == 0))
fi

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
if [ $kilted = 1 ]; then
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
        step pytest run_pytest pytest VS_ENV "$VALVE_SIM_VENV" tests/python
        pytest_lines+=("$(pytest_summary pytest)")
        pytest_skips pytest
    else
        skip pytest "no environment or no binary"
        failed=1
    fi
fi
if [ $jazzy = 1 ]; then
    # The node for Jazzy peers, in a target dir of its own (the Kilted binary stays as it is).
    step build-jazzy cargo build --locked "${profile_flag[@]}" --bin valve_sim \
        --no-default-features --features jazzy --target-dir "${CARGO_TARGET_DIR:-target}/jazzy"
    if [ $rc = 0 ] && [ $jazzy_env_ok = 1 ]; then
        step pytest-jazzy run_pytest pytest-jazzy VS_ENV_JAZZY "$VALVE_SIM_JAZZY_VENV" "${VS_JAZZY_TESTS[@]}"
        pytest_lines+=("$(pytest_summary pytest-jazzy)")
        pytest_skips pytest-jazzy
    else
        skip pytest-jazzy "no Jazzy environment or no Jazzy binary"
        failed=1
    fi
else
    skip pytest-jazzy "--quick without --jazzy"
fi

if [ $strict = 1 ] && [ $skipped -gt 0 ]; then
    steps+=("$(printf '%-12s %-18s' strict "FAILED ($skipped skipped)")")
    failed=1
fi

printf '\n==== summary (%ss in all)\n' $((SECONDS - t_start))
printf '  %s\n' "${steps[@]}"
if [ $skipped -gt 0 ]; then
    printf '\n  SKIPPED: %d pytest case(s) did not run%s; by reason:\n' $skipped \
        "$([ $strict = 1 ] && echo ' (--strict: that fails the run)')"
    printf '    %s\n' "${skip_lines[@]}"
    [ $strict = 1 ] || echo "  (a skip is not a pass: tests/run.sh --strict fails on any; docs/testing.md says how to run them)"
    echo
fi
if [ $failed = 0 ]; then
    echo "tests/run.sh: every step passed"
else
    echo "tests/run.sh: FAILED"
fi
for line in "${pytest_lines[@]}"; do
    [ -z "$line" ] || echo "$line"
done
exit $failed
