"""A split recording on the real node (`record_max_duration`): a run in numbered files, in a
directory named after the run, each file replayable on its own, the directory as a whole
with every seam checked.

The node runs in `sim` mode (simulated time, so a file holds `record_max_duration` of
simulated time whatever the machine's load), a reliable `states` subscriber attached, with
commands and a parameter change while it records, so that setpoints and the parameters in
force cross seams."""

from __future__ import annotations

import signal
from pathlib import Path

from std_msgs.msg import Float64MultiArray
from valve_sim_msgs.msg import ValveStateArray

import harness
import node_support as ns

VALVES = ["a", "b", "c"]


def split_files(workdir: Path) -> list[Path]:
    """The files of the one split run under workdir/recordings, by index."""
    runs = [d for d in (Path(workdir) / "recordings").iterdir() if d.is_dir()]
    if len(runs) != 1:
        return []
    return sorted(runs[0].glob("*.mcap"), key=lambda p: int(p.stem.rsplit("_", 1)[1]))


def test_a_node_run_with_record_max_duration_is_split_and_each_file_and_the_directory_replay(valve_sim, ros, workdir):
    p = ns.start(
        valve_sim,
        ros,
        "-p",
        f"valves:=[{', '.join(VALVES)}]",
        "-p",
        "clock_mode:=sim",
        "-p",
        "record_max_duration:=1.0",
    )
    states = ros.subscribe("/states", ValveStateArray, harness.DEEP)
    ros.wait_matched(states, procs=[p])
    arrays = ros.publisher("/command_voltages", Float64MultiArray)
    target = [6.0, 7.0, 3.0]
    harness.wait_until(
        lambda: arrays.publish(Float64MultiArray(data=target)) or ns.applied(states.messages[-1]) == target
        if states.messages
        else None,
        what="the commands applied",
        interval=0.05,
        procs=[p],
    )
    (r,) = ns.set_params(ros, {"b.supply_pressure": 5.5e5})
    assert r.successful, r.reason
    # Three seams at least: four files, the last one being written.
    harness.wait_until(lambda: len(split_files(workdir)) >= 4, timeout=30.0, what="four files", procs=[p])
    p.stop_cleanly(signal.SIGINT)
    files = split_files(workdir)
    run = files[0].parent
    assert [f.name for f in files] == [f"{run.name}_{k}.mcap" for k in range(len(files))], files
    assert not list((Path(workdir) / "recordings").glob("*.mcap")), "no unsplit file beside the run"
    r = harness.replay(run)
    assert r.returncode == 0, r.stdout + r.stderr
    assert f"{len(files)} files, {len(files) - 1} seams join bit for bit" in r.stdout, r.stdout
    assert "1 parameter changes" in r.stdout, r.stdout
    for k, f in enumerate(files):
        r = harness.replay(f)
        assert r.returncode == 0, (f, r.stdout + r.stderr)
        assert f"file {k} of split run `{run.name}`" in r.stdout, r.stdout
    info = harness.replay("--info", files[1])
    assert info.returncode == 0, info.stderr
    assert f"continues in {files[2].name}" in info.stdout, info.stdout
    # The parameter in force at a later file's first step is in that file's run metadata.
    info = harness.replay("--info", files[-1])
    assert "550000" in info.stdout, info.stdout
