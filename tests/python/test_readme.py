"""The README's commands, run as written, so the README cannot rot.

A fenced block right after a `<!-- readme-test[: KIND] -->` comment is run here:
- no KIND: a `sh` block, run with bash (errexit, pipefail) in an empty directory, with the binary
  under test first on PATH as `valve_sim`;
- `in-repo`: the same, in the repository root (for `tests/setup_env.sh`);
- `lockstep`: a `python` block, run with this rclpy against the real node started with
  `-p clock_mode:=lockstep`; it must print what the README says it prints ("It prints `...`").
Blocks that need a ROS installation (`ros2 ...`, colcon) are not marked: there is none here.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

import harness

REPO = Path(__file__).resolve().parents[2]
README = REPO / "README.md"
MARKED = re.compile(r"<!-- readme-test(?::\s*([\w-]+))? -->\n```(\w+)\n(.*?)\n```", re.S)
SHELL_KINDS = {"scratch", "in-repo"}


def marked_blocks() -> list[tuple[str, str, str]]:
    """(kind, language, text) of every marked block, in README order."""
    return [(kind or "scratch", lang, body) for kind, lang, body in MARKED.findall(README.read_text())]


def _shell_ids() -> list[str]:
    return [f"{i}-{kind}-{body.split()[0]}" for i, (kind, _, body) in enumerate(marked_blocks()) if kind in SHELL_KINDS]


def test_readme_marks_every_kind_of_runnable_block() -> None:
    blocks = marked_blocks()
    kinds = {kind for kind, _, _ in blocks}
    assert kinds == SHELL_KINDS | {"lockstep"}, kinds
    for kind, lang, body in blocks:
        assert lang == ("python" if kind == "lockstep" else "sh"), (kind, lang, body[:80])
    # Every subcommand that runs without ROS is exercised by some marked block.
    text = "\n".join(body for _, _, body in blocks)
    for sub in ("simulate", "replay", "analyze", "plot"):
        assert re.search(rf"^valve_sim {sub}\b", text, re.M), f"no marked README block runs `valve_sim {sub}`"


@pytest.mark.parametrize("index", [int(i.split("-")[0]) for i in _shell_ids()], ids=_shell_ids())
def test_readme_shell_block_runs_as_written(index: int, workdir: Path) -> None:
    kind, _, body = marked_blocks()[index]
    env = dict(os.environ)
    env["PATH"] = f"{Path(harness.valve_sim_bin()).parent}{os.pathsep}{env['PATH']}"
    cwd = REPO if kind == "in-repo" else workdir
    # A reader runs an example again in the same directory: a scratch block must run twice
    # (a fixed `--mcap FILE` once failed the second time: a recording is never overwritten).
    for attempt in ("first", "second") if kind == "scratch" else ("first",):
        run = subprocess.run(
            ["bash", "-euo", "pipefail", "-c", body], cwd=cwd, env=env, capture_output=True, text=True, timeout=600
        )
        assert run.returncode == 0, f"README block exited {run.returncode} on its {attempt} run:\n{body}\n--- stdout\n{run.stdout[-3000:]}\n--- stderr\n{run.stderr[-3000:]}"


def test_readme_topic_pub_examples_keep_the_muscle_pairs_watchdog_fed() -> None:
    # Followed as written, `ros2 topic pub` at its default 1 Hz tripped the launch files' 0.5 s
    # watchdog every second: every example that commands a valve of the pair repeats faster.
    params = yaml.safe_load((REPO / "launch_configs/params/muscle_pair.yaml").read_text())["/**"]["ros__parameters"]
    timeouts = {v: params[v]["command_timeout"] for v in params["valves"]}
    pubs = [line for line in README.read_text().splitlines() if line.startswith("ros2 topic pub")]
    fed = 0
    for line in pubs:
        valve = next((v for v in timeouts if f"/{v}/command_voltage" in line), None)
        if valve is None:
            continue
        rate = re.search(r"\s-r\s+([\d.]+)", line)
        assert rate and float(rate.group(1)) > 1.0 / timeouts[valve], f"starves the {timeouts[valve]} s watchdog: {line}"
        fed += 1
    assert fed >= 2, f"no README example commands the muscle pair's valves: {pubs}"


def test_readme_lockstep_example_runs_and_prints_what_the_readme_says(procs: harness.ProcessGroup, workdir: Path) -> None:
    [example] = [body for kind, _, body in marked_blocks() if kind == "lockstep"]
    promised = re.search(r"It prints `([^`]+)`", README.read_text())
    assert promised, "the README no longer says what the lock-step example prints"
    script = workdir / "lockstep_example.py"
    script.write_text(example + "\n")
    node = procs.valve_sim("--ros-args", "-p", "clock_mode:=lockstep", "-p", "record:=false")
    client = procs.start([sys.executable, str(script)], name="readme-lockstep")
    code = client.wait(timeout=120.0)
    assert code == 0, f"{client.log()}\n--- node\n{node.log()}"
    # The controller really ran: 300 ticks after the first, near its target of 4e5 Pa.
    assert client.stdout().strip() == promised.group(1), client.log()
    pressure = float(re.search(r"pressure_a (\d+) Pa", client.stdout()).group(1))
    assert 3.8e5 < pressure < 4.2e5, pressure


def test_readme_model_parameter_defaults_are_the_default_presets(workdir: Path) -> None:
    # The README once documented `substeps` as 10 while every preset uses 4: compare each row of
    # its parameter tables with what a run of the default preset records (`replay --info`).
    bin_ = harness.valve_sim_bin()
    run = [bin_, "simulate", "--input", "step:to=5", "--duration", "0.01", "--out", "out.csv", "--mcap", "p.mcap"]
    subprocess.run(run, cwd=workdir, check=True, capture_output=True, timeout=60)
    info = subprocess.run([bin_, "replay", "--info", "p.mcap"], cwd=workdir, check=True, capture_output=True, text=True)
    recorded = dict(re.findall(r"^  (\w+) = (\S+)", info.stdout, re.M))
    assert "substeps" in recorded, info.stdout
    rows = dict(re.findall(r"^\| `(\w+)` \| `([^`]+)` \| (?:yes|no) \|", README.read_text(), re.M))
    missing = sorted(set(recorded) - set(rows))
    assert not missing, f"parameters missing from the README's table: {missing}"

    def same(documented: str, actual: str) -> bool:
        try:
            return float(documented) == float(actual)
        except ValueError:
            return documented == actual

    wrong = {name: (rows[name], value) for name, value in recorded.items() if not same(rows[name], value)}
    assert not wrong, f"README default != recorded default (documented, recorded): {wrong}"
