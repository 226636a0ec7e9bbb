"""Shared pytest fixtures for the valve_sim tests (see harness.py for the helpers).

Fixtures, each per test:
- `ros_domain`: an int ROS_DOMAIN_ID that no other test, worker or run on this machine holds.
- `workdir`: an empty temporary directory; processes start in it (the node records MCAP
  under ./recordings by default, so recordings land here). After a test that passed, every
  recording in it must replay bit for bit (`valve_sim replay` exits 0), unless the test is
  marked `unreplayable_recordings` (it leaves a killed or damaged file on purpose).
- `procs`: a harness.ProcessGroup on `ros_domain`; `procs.valve_sim(*args)` starts the real
  binary, `procs.start(cmd)` anything else. Every process is stopped (SIGTERM, then SIGKILL
  after 5 s) at teardown, and a failing test's report shows each one's stdout and stderr.
- `valve_sim`: shorthand for `procs.valve_sim`.
- `ros`: a harness.RosPeer (rclpy node "valve_sim_test" in its own Context on `ros_domain`,
  spun in a background thread). `make_ros_peer(name)` makes more peers on the same domain.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Callable, Iterator

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parent))

import harness  # noqa: E402

_PROCS = pytest.StashKey[harness.ProcessGroup]()


@pytest.hookimpl(wrapper=True, tryfirst=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo) -> Iterator[None]:
    report = yield
    if report.when == "call":
        item._passed = report.passed  # read by the `workdir` fixture's teardown
    group = item.stash.get(_PROCS, None)
    if report.failed and group is not None and group.procs:
        report.sections.append(("processes", group.logs()))
    return report


@pytest.fixture
def ros_domain() -> Iterator[int]:
    lease = harness.DomainLease()
    yield lease.domain_id
    lease.release()


def pytest_configure(config: pytest.Config) -> None:
    config.addinivalue_line(
        "markers",
        "unreplayable_recordings: the test leaves recordings in its workdir that replay refuses on purpose (killed, damaged)",
    )


@pytest.fixture
def workdir(request: pytest.FixtureRequest, tmp_path: Path) -> Iterator[Path]:
    path = tmp_path / "work"
    path.mkdir()
    yield path
    passed = getattr(request.node, "_passed", False)
    if passed and request.node.get_closest_marker("unreplayable_recordings") is None:
        harness.assert_recordings_replay(path)


@pytest.fixture
def procs(request: pytest.FixtureRequest, ros_domain: int, workdir: Path, tmp_path: Path) -> Iterator[harness.ProcessGroup]:
    log_dir = tmp_path / "logs"
    log_dir.mkdir()
    group = harness.ProcessGroup(log_dir, ros_domain, workdir)
    request.node.stash[_PROCS] = group
    yield group
    group.stop_all()


@pytest.fixture
def valve_sim(procs: harness.ProcessGroup) -> Callable[..., harness.ManagedProcess]:
    return procs.valve_sim


@pytest.fixture
def make_ros_peer(ros_domain: int) -> Iterator[Callable[..., harness.RosPeer]]:
    peers: list[harness.RosPeer] = []

    def make(name: str = "valve_sim_test") -> harness.RosPeer:
        peer = harness.RosPeer(ros_domain, name)
        peers.append(peer)
        return peer

    yield make
    for peer in reversed(peers):
        peer.close()


@pytest.fixture
def ros(make_ros_peer: Callable[..., harness.RosPeer]) -> harness.RosPeer:
    return make_ros_peer()
