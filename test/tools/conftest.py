"""Fixtures of the tests that drive dmv_sched with the real ROS 2 tools.

``ros2`` (ros2cli) and ``launch``/``launch_ros`` are not on PyPI: ``scripts/setup.sh``
installs them into ``.venv`` from ``../shared/ros2-tools`` when that folder is there, and a
full ROS 2 install has them anyway. Without them every test here is skipped and says why.
"""

from __future__ import annotations

import importlib.util
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROS2 = Path(sys.prefix) / 'bin' / 'ros2'


def _missing() -> str | None:
    if not ROS2.is_file():
        return f'no ros2 command at {ROS2}'
    for mod in ('launch', 'launch_ros', 'ros2cli', 'ros2launch', 'ros2param'):
        if importlib.util.find_spec(mod) is None:
            return f'python module {mod} is not installed'
    return None


MISSING = _missing()


def pytest_collection_modifyitems(config, items):  # noqa: ARG001 - pytest hook signature
    if MISSING is None:
        return
    skip = pytest.mark.skip(
        reason=f'the real ros2 CLI / launch are absent ({MISSING}): scripts/setup.sh installs '
        'them from ../shared/ros2-tools when that folder exists; a full ROS 2 install has them'
    )
    here = Path(__file__).parent
    for item in items:
        if here in Path(str(item.fspath)).parents:
            item.add_marker(skip)


class Run:
    """A command in its own process group, its output to a file (read while it runs)."""

    def __init__(self, args: list[str], log: Path, env: dict | None = None) -> None:
        self.log = log
        self._f = open(log, 'w')  # noqa: SIM115 - closed in stop()
        self.proc = subprocess.Popen(
            [str(a) for a in args],
            stdout=self._f,
            stderr=subprocess.STDOUT,
            env=env or os.environ.copy(),
            start_new_session=True,
        )

    def text(self) -> str:
        return self.log.read_text(errors='replace')

    def wait_for(self, word: str, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if word in self.text():
                return True
            if self.proc.poll() is not None:
                return word in self.text()
            time.sleep(0.1)
        return False

    def signal(self, sig: int) -> None:
        """``sig`` to the whole group, as a terminal's Ctrl-C does."""
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, sig)

    def wait(self, timeout: float) -> int:
        try:
            return self.proc.wait(timeout=timeout)
        finally:
            self.stop()

    def stop(self) -> None:
        if self.proc.poll() is None:
            try:
                os.killpg(self.proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            self.proc.wait()
        self._f.close()


@pytest.fixture
def runs():
    """Start commands with ``runs(args, log)``; every one is stopped at the end."""
    started: list[Run] = []

    def start(args, log, env=None) -> Run:
        r = Run(args, log, env)
        started.append(r)
        return r

    yield start
    for r in started:
        r.stop()


#: what a crash or a swallowed exception leaves in a log: Python's traceback header, launch's
#: "Caught exception in launch (see debug for traceback)", asyncio's unretrieved task error,
#: and rclpy's context errors of issue 15
CRASH_MARKERS = (
    'Traceback',
    'Caught exception',
    'exception was never retrieved',
    'RCLError',
)


@pytest.fixture(autouse=True)
def ros_log_dir(tmp_path, monkeypatch) -> Path:
    """Every process a test starts logs under ``tmp_path/ros_log`` (``ROS_LOG_DIR``).

    So :func:`assert_no_crash` reads all of it: launch's own ``launch.log`` and each node's
    rcl log file, besides the console output the test captured.
    """
    log_dir = tmp_path / 'ros_log'
    monkeypatch.setenv('ROS_LOG_DIR', str(log_dir))
    return log_dir


def assert_no_crash(console: str, log_dir: Path, nodes: tuple[str, ...] = ()) -> None:
    """No crash marker in ``console`` or in any file under ``log_dir``.

    ``nodes`` (node names, e.g. ``('agent', 'agent', 'bag_player')``): each must have an rcl
    log file there (``python_<pid>_<time>.log``, named after the interpreter, so found by
    the node's logger name in it), so the scan read every process's log.
    """
    for marker in CRASH_MARKERS:
        assert marker not in console, (marker, console[-4000:])
    texts = {}
    for f in sorted(p for p in log_dir.rglob('*') if p.is_file()):
        texts[f.name] = text = f.read_text(errors='replace')
        for marker in CRASH_MARKERS:
            assert marker not in text, (marker, str(f), text[-4000:])
    for name in set(nodes):
        found = sum(1 for t in texts.values() if f'{name}]: ' in t)
        assert found >= nodes.count(name), (name, found, sorted(texts))


@pytest.fixture(scope='session')
def short_bag() -> Path:
    """The paper scenario (embedded Dataset 6, synthetic 1 Hz measurements) over 20 s."""
    from dmv_sched.ros.team.scenario import default_bag

    return default_bag('paper', 630.0, 20.0, 1)
