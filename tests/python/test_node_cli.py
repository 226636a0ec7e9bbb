"""The node's process behaviour: bad arguments, signals, params files and launch files."""

from __future__ import annotations

import ast
import re
import signal
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml
from rcl_interfaces.msg import ParameterType

import harness
import node_support as ns

REPO = Path(__file__).resolve().parents[2]
LAUNCH = REPO / "launch_configs"
PARAMS = sorted((LAUNCH / "params").glob("*.yaml"))


@pytest.mark.parametrize(
    "args, named",
    [
        (["--frobnicate"], "--frobnicate"),
        (["--ros-args", "--frobnicate"], "--frobnicate"),
        (["--ros-args", "-p", "supply_pressure"], "supply_pressure"),
        (["--ros-args", "-p", "supply_pressure:=lots"], "supply_pressure"),
        (["--ros-args", "-p", "supply_pressure:=-1.0"], "supply_pressure"),
        (["--ros-args", "-p", "no_such_parameter:=1"], "no_such_parameter"),
        (["--ros-args", "-p", "clock_mode:=fast"], "clock_mode"),
        (["--ros-args", "-p", "preset:=no_such_valve"], "no_such_valve"),
        (["--ros-args", "-r", "__node:=9lives"], "9lives"),
        (["--ros-args", "-r", "state"], "state"),
        (["--ros-args", "--log-level", "loud"], "loud"),
        (["--ros-args", "--params-file", "/nonexistent/valve.yaml"], "/nonexistent/valve.yaml"),
        (["--ros-args", "-p"], "-p"),
    ],
)
def test_bad_arguments_exit_2_with_one_line_naming_them(procs, args, named):
    p = procs.valve_sim(*args)
    assert p.wait(10) == 2
    lines = p.stderr().strip().splitlines()
    assert len(lines) == 1 and named in lines[0], p.stderr()


def test_bad_domain_id_and_bad_params_file_contents(procs, workdir):
    p = procs.valve_sim(env={"ROS_DOMAIN_ID": "999"})
    assert p.wait(10) == 2 and "ROS_DOMAIN_ID" in p.stderr()
    bad = workdir / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters: [1, 2\n")
    p = procs.valve_sim("--ros-args", "--params-file", str(bad))
    assert p.wait(10) == 2 and "bad.yaml" in p.stderr()
    wrong = workdir / "wrong.yaml"
    wrong.write_text("valve_sim:\n  ros__parameters:\n    failsafe_voltage: 12.0\n")
    p = procs.valve_sim("--ros-args", "--params-file", str(wrong))
    assert p.wait(10) == 2 and "failsafe_voltage" in p.stderr() and "wrong.yaml" in p.stderr()


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_shuts_down_cleanly_within_2_s(valve_sim, ros, sig):
    p = ns.start(valve_sim, ros)
    ros.subscribe("/state", ns.ValveState).wait_for_count(10, procs=[p])
    code, seconds = p.stop(sig, timeout=5.0)
    assert code == 0, p.log()
    assert seconds < 2.0, f"shutdown took {seconds:.2f} s"


def test_a_closed_stderr_does_not_turn_sigint_into_a_panic(valve_sim, ros, workdir):
    # `valve_sim 2>&1 | head -1`, or a node whose `ros2 launch` died: every line it writes
    # after the first, the shutdown's included, goes to a closed pipe.
    p = valve_sim(pipe=True)
    ros.wait_for_node("valve_sim", "/", procs=[p])
    ros.subscribe("/state", ns.ValveState).wait_for_count(10, procs=[p])
    first = p.head(1)
    assert first.startswith("[INFO]"), first
    code, _seconds = p.stop(signal.SIGINT, timeout=10.0)
    assert code == 0, f"exit {code} after SIGINT with a closed stderr"
    r = harness.replay(harness.recording(workdir))
    assert r.returncode == 0, r.stdout + r.stderr


def _file_values(path: Path, fqn: str) -> dict:
    """The parameters a params file gives the node `fqn` (sections matched as the node does)."""
    doc = yaml.safe_load(path.read_text())
    out = {}

    def flat(values: dict, prefix: str = "") -> None:
        # Nested mappings are dotted names, as rcl reads them (a terminal's `thumb: {...}`).
        for k, v in values.items():
            if isinstance(v, dict):
                flat(v, f"{prefix}{k}.")
            else:
                out[f"{prefix}{k}"] = v

    for key, section in doc.items():
        pattern = "^" + re.escape("/" + key.lstrip("/")).replace(r"/\*\*", "(/[^/]+)*").replace(r"\*", "[^/]+") + "$"
        if re.match(pattern, fqn):
            flat(section["ros__parameters"])
    return out


@pytest.mark.parametrize("params_file", PARAMS, ids=[p.stem for p in PARAMS])
def test_every_params_file_loads_into_the_real_node(valve_sim, ros, params_file):
    # muscle_pair.yaml and gripper.yaml are valve terminals (a `valves` list): their parameters
    # are checked by describing them (the list of a terminal's names can be larger than one
    # datagram; README, Known limitations).
    namespace = "/"
    p = ns.start(valve_sim, ros, "-r", f"__ns:={namespace}", "--params-file", str(params_file), "-p", "record:=false", ns=namespace)
    node = ns.fqn(ns=namespace)
    expected = {k: v for k, v in _file_values(params_file, node).items() if k != "record"}
    assert expected, f"{params_file.name} has no section for {node}"
    described = ns.describe(ros, list(expected), node)
    for k in expected:
        assert described[k].type != ParameterType.PARAMETER_NOT_SET, f"{k} from {params_file.name} is not a parameter of the node"
    got = ns.get_params(ros, list(expected), node)
    for k, v in expected.items():
        assert got[k] == pytest.approx(v) if isinstance(v, float) else got[k] == v, (k, got[k], v)
    assert p.running()


def _python_launch_references(path: Path) -> list[Path]:
    """Files a Python launch file refers to: string constants ending in .yaml/.py/.xml (joined
    to its PARAMS_DIR), plus params/<DEFAULT_PRESET>.yaml."""
    tree = ast.parse(path.read_text(), filename=str(path))
    consts = {
        t.id: n.value.value
        for n in ast.walk(tree)
        if isinstance(n, ast.Assign) and isinstance(n.value, ast.Constant)
        for t in n.targets
        if isinstance(t, ast.Name)
    }
    assert "generate_launch_description" in {n.name for n in ast.walk(tree) if isinstance(n, ast.FunctionDef)}
    refs = [
        LAUNCH / "params" / n.value
        for n in ast.walk(tree)
        if isinstance(n, ast.Constant) and isinstance(n.value, str) and re.fullmatch(r"[\w./-]+\.(yaml|py|xml)", n.value)
    ]
    refs.append(LAUNCH / "params" / f"{consts['DEFAULT_PRESET']}.yaml")
    return refs


def _xml_launch_references(path: Path) -> list[Path]:
    """Files an XML launch file refers to, with $(var x) replaced by the argument defaults."""
    root = ET.parse(path).getroot()
    assert root.tag == "launch"
    defaults = {a.get("name"): a.get("default") for a in root.iter("arg")}
    refs = []
    for e in root.iter("executable"):
        cmd = re.sub(r"\$\(var (\w+)\)", lambda m: defaults[m[1]], e.get("cmd"))
        cmd = cmd.replace("$(dirname)", str(LAUNCH))
        assert "$(" not in cmd, cmd
        refs += [Path(t) for t in cmd.split() if t.endswith((".yaml", ".py", ".xml"))]
        assert "--params-file" in cmd
    return refs


@pytest.mark.parametrize("launch_file", sorted(LAUNCH.glob("*.launch.*")), ids=lambda p: p.name)
def test_launch_files_parse_and_refer_only_to_existing_files(launch_file):
    refs = _python_launch_references(launch_file) if launch_file.suffix == ".py" else _xml_launch_references(launch_file)
    assert refs, f"{launch_file.name} refers to no params file"
    for ref in refs:
        assert ref.is_file(), f"{launch_file.name} refers to {ref}, which does not exist"


def test_every_preset_has_a_params_file(valve_sim, ros):
    p = ns.start(valve_sim, ros, "-p", "record:=false")
    d = ns.describe(ros, ["preset"])["preset"]
    presets = d.description.split("one of: ")[1].split(".")[0].split(", ")
    assert presets and all((LAUNCH / "params" / f"{name}.yaml").is_file() for name in presets), presets
    p.stop()
