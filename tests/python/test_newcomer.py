"""What a first-time user does: sets a float parameter to an integer (replay stays bit-exact),
sets `use_sim_time` (accepted), looks for `~/step` (offered in lock-step only), and asks for
`--log-level debug` (the node's debug lines are printed)."""

from __future__ import annotations

import signal

import pytest

import harness
import node_support as ns

START_LINE = "valve_sim started:"


def _started_line(proc) -> str:
    line = harness.wait_until(
        lambda: next((l for l in proc.stderr().splitlines() if START_LINE in l), None),
        what="the start-up line",
        procs=[proc],
    )
    return line


@pytest.mark.parametrize("mode", ["lockstep", "wall"])
def test_integer_set_on_a_float_parameter_replays_identically(valve_sim, ros, workdir, mode):
    # `ros2 param set /valve_sim supply_pressure 800000` sends an integer: the node takes it as
    # the float 8e5, and replay (which re-applies the recorded change) must accept it too.
    proc = valve_sim("--ros-args", "-p", f"clock_mode:={mode}")
    ros.wait_for_node("valve_sim", procs=[proc])
    if mode == "lockstep":
        ns.step(ros, 7.5, 100, procs=[proc])
    (r,) = ns.set_params(ros, {"supply_pressure": 800000})
    assert r.successful, r.reason
    assert ns.get_params(ros, ["supply_pressure"])["supply_pressure"] == 8e5
    if mode == "lockstep":
        state = ns.step(ros, 7.5, 100, procs=[proc])
    else:
        states = ros.subscribe("/state", ns.ValveState)
        state = states.wait_for(lambda s: s.supply_pressure == 8e5, procs=[proc])
    assert state.supply_pressure == 8e5
    proc.stop_cleanly(signal.SIGTERM)
    r = harness.replay(harness.recording(workdir))
    assert r.returncode == 0, r.stdout + r.stderr
    assert "identical" in r.stdout and "1 parameter changes" in r.stdout, r.stdout


def test_use_sim_time_is_accepted_on_the_command_line_and_from_a_wildcard_params_file(valve_sim, ros, workdir):
    proc = ns.start(valve_sim, ros, "-p", "record:=false", "-p", "use_sim_time:=true")
    assert ns.get_params(ros, ["use_sim_time"])["use_sim_time"] is True
    d = ns.describe(ros, ["use_sim_time"])["use_sim_time"]
    assert d.read_only and "/clock" in d.description, d.description
    assert "use_sim_time is true: clock_mode wall keeps the system clock" in proc.stderr(), proc.stderr()
    proc.stop(signal.SIGINT)

    # A second node name: the first one's endpoints may linger in the graph for a moment.
    params = workdir / "sim_time.yaml"
    params.write_text("/**:\n  ros__parameters:\n    use_sim_time: true\n")
    args = ["-r", "__node:=valve_b", "-p", "record:=false", "-p", "clock_mode:=sim", "--params-file", str(params)]
    proc = ns.start(valve_sim, ros, *args, name="valve_b")
    assert ns.get_params(ros, ["use_sim_time"], node="/valve_b")["use_sim_time"] is True
    assert "this node is the time source" in proc.stderr(), proc.stderr()
    assert "use_sim_time" in ns.list_params_on_this_host(ros, node="/valve_b")


#: The services of the node in every clock mode: ~/reset and the parameter services.
EVERY_MODE = {"/valve_sim/reset"} | {
    f"/valve_sim/{name}"
    for name in (
        "describe_parameters",
        "get_parameter_types",
        "get_parameters",
        "list_parameters",
        "set_parameters",
        "set_parameters_atomically",
    )
}


@pytest.mark.parametrize("mode", ["wall", "sim", "lockstep"])
def test_step_service_is_offered_only_in_lockstep(valve_sim, ros, mode):
    proc = ns.start(valve_sim, ros, "-p", "record:=false", "-p", f"clock_mode:={mode}")
    step = {"/valve_sim/step"} if mode == "lockstep" else set()
    # What the node says it serves (the start-up line ends with its services).
    line = _started_line(proc)
    assert set(line.split("; services ")[-1].split(", ")) == {"/valve_sim/reset"} | step, line

    # What the graph shows: discovery has no order, so the node's whole set of services is
    # waited for, and then it must be exactly that set.
    want = EVERY_MODE | step

    def services() -> set[str] | None:
        names = {n for n, _ in ros.node.get_service_names_and_types_by_node("valve_sim", "/")}
        return names if names >= want else None

    names = harness.wait_until(services, what=lambda: f"the services {sorted(want)}", procs=[proc])
    assert names == want, sorted(names)


def test_log_level_debug_prints_the_nodes_debug_lines(valve_sim, ros):
    proc = ns.start(valve_sim, ros, "-p", "record:=false", "--log-level", "debug")
    _started_line(proc)
    debug = [l for l in proc.stderr().splitlines() if l.startswith("[DEBUG]")]
    assert any("parameter supply_pressure = " in l for l in debug), proc.stderr()
    assert any("parameter use_sim_time = false" in l for l in debug), proc.stderr()
    # At the default level (info) there are none.
    proc.stop(signal.SIGINT)
    proc = ns.start(valve_sim, ros, "-r", "__node:=valve_b", "-p", "record:=false", name="valve_b")
    _started_line(proc)
    assert "[DEBUG]" not in proc.stderr(), proc.stderr()
