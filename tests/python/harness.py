"""Test harness for valve_sim: the real binary as a subprocess, a real rclpy peer, and waits.

Used through the fixtures in conftest.py; importable from tests/bench too. Every wait has a
timeout and fails with a message that says what it waited for; waits also fail at once, with
the process's log, when a watched process has exited.

The tests run with the environment tests/run.sh sets up (see tests/setup_env.sh):
VALVE_SIM_BIN (the binary), RMW_IMPLEMENTATION=rmw_fastrtps_cpp, and the built valve_sim_msgs
on PYTHONPATH / LD_LIBRARY_PATH / AMENT_PREFIX_PATH.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import select
import shutil
import signal
import subprocess
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Iterator, Sequence

import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

#: What `ros2 topic pub` / `ros2 topic echo` use on Jazzy and Kilted: reliable, volatile,
#: keep-last 10.
DEFAULT_QOS = QoSProfile(
    depth=10,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
#: Sensor data: best effort, keep-last 5.
SENSOR_QOS = qos_profile_sensor_data
#: Bursts of ticks (one `~/step` of many, or a 1 kHz stream read by a Python callback that lags
#: for a moment) must all be kept: a reader keeping the last 10 loses some.
DEEP = QoSProfile(
    depth=1000,
    history=HistoryPolicy.KEEP_LAST,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

DEFAULT_TIMEOUT = 20.0  # s; discovery between Fast DDS and rustdds takes up to a few seconds


class WaitTimeout(AssertionError):
    """A wait helper ran out of time."""


class ProcessExited(AssertionError):
    """A watched process exited while a wait helper was waiting."""


# --------------------------------------------------------------------------- ROS domain IDs

#: Domain IDs whose ports are valid on Linux (ROS 2's guidance: 0-101 and 215-232). 0 is left
#: out: it is everybody's default, so a node someone started by hand would join the test.
DOMAIN_IDS = tuple(range(1, 102)) + tuple(range(215, 233))
_DOMAIN_LOCK_DIR = Path(os.environ.get("VALVE_SIM_DOMAIN_LOCKS", tempfile.gettempdir())) / (
    "valve_sim-domain-locks"
)


class DomainLease:
    """A ROS_DOMAIN_ID held exclusively, machine-wide, while the lease is open.

    Each candidate ID has a lock file; an ID is taken with a non-blocking flock, so test runs
    in other worktrees, other pytest workers and the bench never share a domain with this test.
    The lock goes with the file descriptor, so a crashed run frees its IDs.
    """

    _next = 0
    _next_lock = threading.Lock()

    def __init__(self) -> None:
        _DOMAIN_LOCK_DIR.mkdir(parents=True, exist_ok=True)
        with DomainLease._next_lock:
            start = (os.getpid() * 7 + DomainLease._next) % len(DOMAIN_IDS)
            DomainLease._next += 1
        for i in range(len(DOMAIN_IDS)):
            domain = DOMAIN_IDS[(start + i) % len(DOMAIN_IDS)]
            fd = os.open(_DOMAIN_LOCK_DIR / f"{domain}.lock", os.O_CREAT | os.O_RDWR, 0o666)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                continue
            self.domain_id = domain
            self._fd: int | None = fd
            return
        raise RuntimeError(f"all {len(DOMAIN_IDS)} ROS domain IDs are in use on this machine")

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


# --------------------------------------------------------------------------- waiting


def wait_until(
    predicate: Callable[[], Any],
    timeout: float = DEFAULT_TIMEOUT,
    what: str | Callable[[], str] = "condition",
    interval: float = 0.02,
    procs: Iterable["ManagedProcess"] = (),
) -> Any:
    """Polls `predicate` until it returns something truthy, and returns that.

    Raises WaitTimeout naming `what` (a string, or a function giving one at the time of the
    failure) after `timeout` seconds, or ProcessExited (with the log) as soon as one of `procs`
    is no longer running.
    """
    procs = tuple(procs)
    deadline = time.monotonic() + timeout
    while True:
        value = predicate()
        if value:
            return value
        for p in procs:
            p.check_running()
        if time.monotonic() >= deadline:
            raise WaitTimeout(f"timed out after {timeout:.1f} s waiting for {what() if callable(what) else what}")
        time.sleep(interval)


def wait_future(future: Any, timeout: float = DEFAULT_TIMEOUT, what: str = "a service response") -> Any:
    """Waits for an rclpy Future completed by the peer's spinning thread; returns its result."""
    done = threading.Event()
    future.add_done_callback(lambda _f: done.set())
    if not done.wait(timeout):
        future.cancel()
        raise WaitTimeout(f"timed out after {timeout:.1f} s waiting for {what}")
    return future.result()


# --------------------------------------------------------------------------- processes


class ManagedProcess:
    """A subprocess with its stdout and stderr in files, always ended at teardown. With
    `pipe=True` both go to one pipe instead, as in `cmd 2>&1 | head -1`, read by `head()`
    (the log files stay empty)."""

    def __init__(
        self,
        cmd: Sequence[str],
        log_dir: Path,
        name: str,
        env: dict[str, str],
        cwd: Path,
        pipe: bool = False,
    ) -> None:
        self.cmd = [str(c) for c in cmd]
        self.name = name
        self.cwd = cwd
        self.stdout_path = log_dir / f"{name}.stdout"
        self.stderr_path = log_dir / f"{name}.stderr"
        # If this process dies without its teardown (SIGKILL, a CI time limit), the child gets
        # SIGTERM from the kernel instead of running on at 1 kHz (setpriv execs: same pid).
        # The parent-death signal follows the thread that started the child: start processes
        # from the main thread.
        guard = ["setpriv", "--pdeathsig", "TERM", "--"] if shutil.which("setpriv") else []
        self._pipe: int | None = None
        with open(self.stdout_path, "wb") as out, open(self.stderr_path, "wb") as err:
            if pipe:
                self._pipe, write_end = os.pipe()
                out = err = write_end  # type: ignore[assignment]
            self.popen = subprocess.Popen(
                guard + self.cmd,
                stdin=subprocess.DEVNULL,
                stdout=out,
                stderr=err,
                env=env,
                cwd=cwd,
                start_new_session=True,  # a ^C of pytest does not reach it; we end it ourselves
            )
            if pipe:
                os.close(write_end)
        self.pid = self.popen.pid
        self.started = time.monotonic()

    @property
    def returncode(self) -> int | None:
        return self.popen.poll()

    def running(self) -> bool:
        return self.popen.poll() is None

    def stdout(self) -> str:
        return self.stdout_path.read_text(errors="replace")

    def stderr(self) -> str:
        return self.stderr_path.read_text(errors="replace")

    def log(self, tail: int = 200) -> str:
        """The last `tail` lines of stdout and of stderr, for failure messages."""
        parts = []
        for label, text in (("stdout", self.stdout()), ("stderr", self.stderr())):
            lines = text.splitlines()
            cut = f" (last {tail} of {len(lines)} lines)" if len(lines) > tail else ""
            parts.append(f"--- {self.name} {label}{cut}:\n" + "\n".join(lines[-tail:]))
        return "\n".join(parts)

    def check_running(self) -> None:
        rc = self.popen.poll()
        if rc is not None:
            raise ProcessExited(f"{self.name} exited with code {rc}: {' '.join(self.cmd)}\n{self.log()}")

    def wait(self, timeout: float) -> int:
        """Waits for the process to exit by itself; returns its exit code."""
        try:
            return self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            raise WaitTimeout(f"{self.name} still running {timeout:.1f} s later\n{self.log()}") from None

    def head(self, lines: int = 1, timeout: float = DEFAULT_TIMEOUT) -> str:
        """With `pipe=True`: reads the first `lines` lines of the output, then closes the pipe
        as `| head -n LINES` does when it exits (the process's next writes fail with EPIPE).
        Returns what it read."""
        assert self._pipe is not None, "started without pipe=True"
        got = b""
        deadline = time.monotonic() + timeout
        while got.count(b"\n") < lines:
            if not select.select([self._pipe], [], [], max(0.0, deadline - time.monotonic()))[0]:
                raise WaitTimeout(f"{self.name}: {lines} lines of output not there after {timeout:.1f} s: {got!r}")
            chunk = os.read(self._pipe, 65536)
            if not chunk:
                raise ProcessExited(f"{self.name} closed its output after {got!r} (exit {self.popen.wait()})")
            got += chunk
        os.close(self._pipe)
        self._pipe = None
        return got.decode(errors="replace")

    def send_signal(self, sig: int) -> None:
        if self.running():
            self.popen.send_signal(sig)

    def stop(self, sig: int = signal.SIGTERM, timeout: float = 5.0) -> tuple[int, float]:
        """Sends `sig`, waits up to `timeout` s, then SIGKILLs. Returns (exit code, seconds
        from the signal to the exit). The exit code of a killed process is -9."""
        if self._pipe is not None:  # a full pipe would block the process's writes
            os.close(self._pipe)
            self._pipe = None
        t0 = time.monotonic()
        if self.running():
            self.popen.send_signal(sig)
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                self.popen.kill()
                self.popen.wait()
        return self.popen.returncode, time.monotonic() - t0

    def stop_cleanly(self, sig: int = signal.SIGINT, within: float = 2.0) -> None:
        """Sends `sig` and asserts that the process exits with code 0 less than `within` s
        later (SIGKILLed after 5 s, which fails too)."""
        code, took = self.stop(sig, timeout=5.0)
        assert code == 0, f"exit {code} after {signal.Signals(sig).name}\n{self.log()}"
        assert took < within, f"shutdown took {took:.2f} s after {signal.Signals(sig).name} (limit {within} s)"

    def cpu_seconds(self) -> float:
        """utime + stime of the (running) process so far, from /proc/<pid>/stat."""
        return cpu_seconds(self.pid)


def cpu_seconds(pid: int) -> float:
    """User plus system CPU time of a process, in seconds, from /proc/<pid>/stat."""
    stat = Path(f"/proc/{pid}/stat").read_text()
    fields = stat[stat.rindex(")") + 2 :].split()  # the command name may contain spaces
    utime, stime = int(fields[11]), int(fields[12])  # fields 14 and 15 of proc(5)
    return (utime + stime) / os.sysconf("SC_CLK_TCK")


def valve_sim_bin() -> str:
    """The binary under test: $VALVE_SIM_BIN (tests/run.sh sets it)."""
    path = os.environ.get("VALVE_SIM_BIN")
    if not path:
        raise RuntimeError("VALVE_SIM_BIN is not set: run the tests through tests/run.sh")
    if not os.access(path, os.X_OK):
        raise RuntimeError(f"VALVE_SIM_BIN={path} is not an executable file (not built?)")
    return path


def run_valve_sim(*args: Any, cwd: Path | None = None, timeout: float = 120.0) -> subprocess.CompletedProcess:
    """Runs `valve_sim ARGS` (a command that ends by itself: `simulate`, `replay`, ...) with its
    output captured as text; returns it whatever the exit code."""
    cmd = [valve_sim_bin(), *map(str, args)]
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)


def replay(*args: Any) -> subprocess.CompletedProcess:
    """`valve_sim replay ARGS` (the recording's path among them)."""
    return run_valve_sim("replay", *args)


def simulate(workdir: Path, *args: Any) -> subprocess.CompletedProcess:
    """`valve_sim simulate ARGS` run in `workdir`; asserts that it succeeded."""
    r = run_valve_sim("simulate", *args, cwd=workdir)
    assert r.returncode == 0, r.stdout + r.stderr
    return r


def recording(workdir: Path) -> Path:
    """The one MCAP recording under `workdir/recordings` (where the node and `simulate` record
    by default when started in `workdir`); fails unless there is exactly one."""
    files = sorted((Path(workdir) / "recordings").glob("*.mcap"))
    assert len(files) == 1, f"expected one recording, found {files}"
    return files[0]


def assert_recordings_replay(workdir: Path) -> None:
    """Every MCAP recording under `workdir` (the node's, `simulate`'s, each file of a split run)
    replays bit for bit: `valve_sim replay FILE` exits 0."""
    for path in sorted(Path(workdir).rglob("*.mcap")):
        r = replay(path)
        assert r.returncode == 0, f"`valve_sim replay {path}` exited {r.returncode}: {r.stdout}{r.stderr}"


class ProcessGroup:
    """Starts processes for one test and ends every one of them at teardown."""

    def __init__(self, log_dir: Path, domain_id: int, cwd: Path) -> None:
        self.log_dir = log_dir
        self.domain_id = domain_id
        self.cwd = cwd
        self.procs: list[ManagedProcess] = []

    def env(self, extra: dict[str, str] | None = None) -> dict[str, str]:
        env = dict(os.environ)
        env["ROS_DOMAIN_ID"] = str(self.domain_id)
        env.setdefault("RUST_BACKTRACE", "1")
        for k, v in (extra or {}).items():
            if v is None:
                env.pop(k, None)
            else:
                env[k] = str(v)
        return env

    def start(
        self,
        cmd: Sequence[str],
        env: dict[str, str] | None = None,
        cwd: Path | None = None,
        name: str | None = None,
        pipe: bool = False,
    ) -> ManagedProcess:
        """Starts `cmd` on this test's ROS domain. `env` adds to (a None value removes from)
        the inherited environment; cwd defaults to the test's working directory; `pipe`: see
        ManagedProcess."""
        name = name or f"{Path(cmd[0]).name}-{len(self.procs) + 1}"
        proc = ManagedProcess(cmd, self.log_dir, name, self.env(env), Path(cwd or self.cwd), pipe)
        self.procs.append(proc)
        return proc

    def valve_sim(
        self, *args: str, env: dict[str, str] | None = None, cwd: Path | None = None, pipe: bool = False
    ) -> ManagedProcess:
        """Starts the real valve_sim binary with `args` (e.g. "--ros-args", "-p", "rate_hz:=500")."""
        n = sum(1 for p in self.procs if p.name.startswith("valve_sim"))
        return self.start([valve_sim_bin(), *args], env=env, cwd=cwd, name=f"valve_sim-{n + 1}", pipe=pipe)

    def stop_all(self) -> None:
        for proc in self.procs:
            proc.stop()

    def logs(self) -> str:
        return "\n".join(f"$ {' '.join(p.cmd)}  (exit {p.returncode})\n{p.log()}" for p in self.procs)


# --------------------------------------------------------------------------- rclpy peer


@dataclass
class Received:
    """One received message: the message and the local receive times."""

    msg: Any
    monotonic_ns: int
    wall_ns: int


@dataclass
class Collector:
    """Collects every message of one subscription, thread-safe."""

    topic: str
    subscription: Any = None
    _items: list[Received] = field(default_factory=list)
    _cond: threading.Condition = field(default_factory=threading.Condition)

    def _on_msg(self, msg: Any) -> None:
        item = Received(msg, time.monotonic_ns(), time.time_ns())
        with self._cond:
            self._items.append(item)
            self._cond.notify_all()

    @property
    def received(self) -> list[Received]:
        with self._cond:
            return list(self._items)

    @property
    def messages(self) -> list[Any]:
        return [r.msg for r in self.received]

    def __len__(self) -> int:
        with self._cond:
            return len(self._items)

    def clear(self) -> None:
        with self._cond:
            self._items.clear()

    def publisher_count(self) -> int:
        return self.subscription.get_publisher_count()

    def wait_for(
        self,
        predicate: Callable[[Any], bool] = lambda _m: True,
        timeout: float = DEFAULT_TIMEOUT,
        start: int = 0,
        what: str | None = None,
        procs: Iterable[ManagedProcess] = (),
    ) -> Any:
        """Waits for a message (from index `start` on) that satisfies `predicate`; returns it."""
        idx = start

        def find() -> Any:
            nonlocal idx
            with self._cond:
                items = self._items[idx:]
                idx = len(self._items)
            for item in items:
                if predicate(item.msg):
                    return item
            return None

        item = wait_until(find, timeout, what or f"a matching message on {self.topic}", procs=procs)
        return item.msg

    def wait_for_count(self, n: int, timeout: float = DEFAULT_TIMEOUT, procs: Iterable[ManagedProcess] = ()) -> list[Any]:
        """Waits until at least `n` messages have arrived; returns all received so far."""
        wait_until(lambda: len(self) >= n, timeout, lambda: f"{n} messages on {self.topic} (have {len(self)})", procs=procs)
        return self.messages


class RosPeer:
    """An rclpy node in its own Context on one ROS domain, spun by a background thread."""

    def __init__(self, domain_id: int, name: str = "valve_sim_test") -> None:
        self.domain_id = domain_id
        self.context = Context()
        # No signal handlers: pytest keeps ^C, and a test's SIGTERM to the node is not ours.
        rclpy.init(context=self.context, domain_id=domain_id, signal_handler_options=SignalHandlerOptions.NO)
        self.node: Node = rclpy.create_node(name, context=self.context)
        self._clients: dict[tuple[Any, str], Any] = {}
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, name=f"rclpy-spin-{domain_id}", daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception:  # the context was shut down under it
            if self.context.ok():
                raise

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=5.0)
        self._thread.join(timeout=5.0)
        self.node.destroy_node()
        self.context.try_shutdown()

    # -- graph
    def node_names(self) -> list[tuple[str, str]]:
        """(name, namespace) of every node this peer has discovered, itself included."""
        return self.node.get_node_names_and_namespaces()

    def topics(self) -> dict[str, list[str]]:
        return dict(self.node.get_topic_names_and_types())

    def wait_for_node(
        self, name: str, namespace: str = "/", timeout: float = DEFAULT_TIMEOUT, procs: Iterable[ManagedProcess] = ()
    ) -> None:
        wait_until(
            lambda: (name, namespace) in self.node_names(),
            timeout,
            lambda: f"node {namespace.rstrip('/')}/{name} (seen: {self.node_names()})",
            interval=0.1,
            procs=procs,
        )

    def wait_for_topic(
        self,
        topic: str,
        type_name: str | None = None,
        timeout: float = DEFAULT_TIMEOUT,
        procs: Iterable[ManagedProcess] = (),
    ) -> list[str]:
        """Waits for `topic` (absolute name) to appear in the graph, with `type_name` (e.g.
        "std_msgs/msg/Float64") among its types if given; returns its types."""

        def found() -> list[str] | None:
            types = self.topics().get(topic)
            if types and (type_name is None or type_name in types):
                return types
            return None

        return wait_until(
            found, timeout, lambda: f"topic {topic} [{type_name or 'any type'}] (graph: {self.topics()})", interval=0.1, procs=procs
        )

    def wait_for_publishers(
        self, topic: str, n: int = 1, timeout: float = DEFAULT_TIMEOUT, procs: Iterable[ManagedProcess] = ()
    ) -> None:
        wait_until(lambda: self.node.count_publishers(topic) >= n, timeout, f"{n} publisher(s) on {topic}", procs=procs)

    def wait_for_subscribers(
        self, topic: str, n: int = 1, timeout: float = DEFAULT_TIMEOUT, procs: Iterable[ManagedProcess] = ()
    ) -> None:
        wait_until(lambda: self.node.count_subscribers(topic) >= n, timeout, f"{n} subscriber(s) on {topic}", procs=procs)

    # -- endpoints
    def subscribe(self, topic: str, msg_type: Any, qos: QoSProfile = DEFAULT_QOS) -> Collector:
        """Subscribes and collects everything that arrives on `topic`."""
        col = Collector(topic)
        col.subscription = self.node.create_subscription(msg_type, topic, col._on_msg, qos)
        return col

    def publisher(self, topic: str, msg_type: Any, qos: QoSProfile = DEFAULT_QOS) -> Any:
        return self.node.create_publisher(msg_type, topic, qos)

    def wait_matched(
        self, endpoint: Any, n: int = 1, timeout: float = DEFAULT_TIMEOUT, procs: Iterable[ManagedProcess] = ()
    ) -> None:
        """Waits until a publisher has `n` matched subscriptions, or a Collector / subscription
        has `n` matched publishers (QoS-compatible ones only, unlike the graph counts)."""
        if isinstance(endpoint, Collector):
            count, what = endpoint.publisher_count, f"{n} matched publisher(s) on {endpoint.topic}"
        elif hasattr(endpoint, "get_subscription_count"):
            count, what = endpoint.get_subscription_count, f"{n} matched subscription(s) on {endpoint.topic_name}"
        else:
            count, what = endpoint.get_publisher_count, f"{n} matched publisher(s) on {endpoint.topic_name}"
        wait_until(lambda: count() >= n, timeout, what, procs=procs)

    def collect(
        self,
        topic: str,
        msg_type: Any,
        seconds: float,
        qos: QoSProfile = DEFAULT_QOS,
        timeout: float = DEFAULT_TIMEOUT,
        procs: Iterable[ManagedProcess] = (),
    ) -> list[Received]:
        """Subscribes, waits for a matched publisher and the first message, then collects for
        `seconds` more and returns what arrived in that window (first message included)."""
        col = self.subscribe(topic, msg_type, qos)
        try:
            self.wait_matched(col, timeout=timeout, procs=procs)
            col.wait_for_count(1, timeout, procs=procs)
            first = len(col) - 1
            time.sleep(seconds)
            return col.received[first:]
        finally:
            self.node.destroy_subscription(col.subscription)

    def call(
        self,
        srv_type: Any,
        name: str,
        request: Any,
        timeout: float = DEFAULT_TIMEOUT,
        procs: Iterable[ManagedProcess] = (),
    ) -> Any:
        """Calls service `name` once (waiting for it to appear first); returns the response.

        One client per (type, service) for the peer's life, as an rclpy node keeps its clients:
        a client made for each call made about one call in five take 3 s against the node.
        Its request writer is new each time; the client sees the service ready once it has
        matched the service's endpoints, and writes the request at once, often before the
        node's rustdds has matched that writer from discovery. rustdds drops DATA from an
        unmatched writer, and Fast DDS resends it only at its writer's next periodic
        HEARTBEAT (3 s by default). docs/upstream-rustdds-first-request.md has the capture."""
        client = self._clients.get((srv_type, name))
        if client is None:
            client = self._clients[(srv_type, name)] = self.node.create_client(srv_type, name)
        wait_until(client.service_is_ready, timeout, f"service {name}", interval=0.05, procs=procs)
        return wait_future(client.call_async(request), timeout, f"the response of {name}")


@contextlib.contextmanager
def bench_session(peer_name: str = "valve_sim_bench") -> Iterator[tuple[ProcessGroup, RosPeer]]:
    """For a benchmark in tests/bench (the tests have fixtures for this): a ROS domain of its
    own, a ProcessGroup in a temporary directory (its processes start there) and an rclpy peer
    on that domain. On the way out every process is stopped, the peer closed and the domain
    released."""
    lease = DomainLease()
    try:
        with tempfile.TemporaryDirectory(prefix="valve_sim_bench_") as tmp:
            group = ProcessGroup(Path(tmp), lease.domain_id, Path(tmp))
            peer = None
            try:
                peer = RosPeer(lease.domain_id, peer_name)
                yield group, peer
            finally:
                if peer is not None:
                    peer.close()
                group.stop_all()
    finally:
        lease.release()
