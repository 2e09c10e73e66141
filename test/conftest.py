"""Test-session set-up shared by every test.

DDS isolation: discovery is machine-wide, so the session picks its own
``ROS_DOMAIN_ID`` (from the pid, unless the caller set one) and restricts
discovery to localhost before any test imports rclpy. Processes started through
the ``procs`` fixture run in their own process group and are always stopped,
also when the test fails.

Hypothesis runs derandomized (profile ``dmv``: examples depend on the test alone, not
on the run), so a file run alone and the full suite see the same examples, and keeps
no example database. The terminal summary reports how many reruns happened (the goal
is none; a rerun marker must say next to it why the test can need one).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from hypothesis import settings

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / 'test'))  # shared test helpers (dmv_reference)

os.environ.setdefault('ROS_DOMAIN_ID', str(1 + os.getpid() % 100))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.setdefault('AMENT_PREFIX_PATH', sys.prefix)
os.environ.setdefault('RCUTILS_LOGGING_BUFFERED_STREAM', '0')
os.environ.setdefault('PYTHONUNBUFFERED', '1')

settings.register_profile('dmv', derandomize=True, database=None, deadline=None)
settings.load_profile('dmv')
# Hypothesis (>= 6.131) also biases generation with numeric constants it finds in every
# non-test module loaded so far, so a test's examples would depend on which product
# modules the tests before it imported (a file run alone and the full run differ).
# With that pool kept empty, the examples depend on the test alone. Internal API of the
# pinned version (requirements/dev.txt); without it nothing is patched.
try:
    from hypothesis.internal.conjecture import providers as _providers

    if hasattr(_providers, '_get_local_constants'):
        _providers._get_local_constants = lambda: _providers._local_constants
except ImportError:  # pragma: no cover - another Hypothesis layout
    pass


class Procs:
    """Starts processes for a test and stops every one of them afterwards."""

    def __init__(self) -> None:
        self._procs: list[subprocess.Popen] = []

    def start(self, args: list[str], **kwargs) -> subprocess.Popen:
        """Start ``args`` in a new process group (stdout/stderr piped as text by default)."""
        kwargs.setdefault('stdout', subprocess.PIPE)
        kwargs.setdefault('stderr', subprocess.PIPE)
        kwargs.setdefault('text', True)
        kwargs.setdefault('env', os.environ.copy())
        proc = subprocess.Popen(args, start_new_session=True, **kwargs)
        self._procs.append(proc)
        return proc

    def stop_all(self, grace_s: float = 5.0) -> None:
        """SIGINT every group, then SIGKILL what is still alive after ``grace_s``."""
        for proc in self._procs:
            if proc.poll() is None:
                try:
                    os.killpg(proc.pid, signal.SIGINT)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + grace_s
        for proc in self._procs:
            try:
                proc.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                try:
                    os.killpg(proc.pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass
                proc.wait()


@pytest.fixture
def procs():
    """Process starter whose processes are stopped after the test, pass or fail."""
    p = Procs()
    try:
        yield p
    finally:
        p.stop_all()


_FUZZ_SHARES: list[str] = []


@pytest.fixture
def fuzz_share(record_property):
    """record(name, accepted, total, minimum): report a fuzz test's accepted share, assert it.

    The line travels as a property of the test's report, so the summary has it also when
    the test ran in a pytest-xdist worker (scripts/test.sh runs the in-process tests so).
    """

    def record(name: str, accepted: int, total: int, minimum: float) -> None:
        share = accepted / total if total else 0.0
        record_property(
            'dmv_fuzz_share',
            f'{name}: {accepted} of {total} generated inputs accepted ({share:.0%})',
        )
        assert share >= minimum, (
            f'{name}: only {share:.0%} of {total} generated inputs were accepted '
            f'(< {minimum:.0%}); the assertions on accepted data barely ran'
        )

    return record


@pytest.fixture(scope='session')
def repo() -> Path:
    """The repository root."""
    return REPO


# -- short slices of the embedded Dataset 6 (sim and evaluation tests) ---------------
@pytest.fixture(scope='session')
def ds6():
    """The embedded Dataset 6 (loaded once)."""
    from dmv_sched.io.utias import load_dataset

    return load_dataset('embedded')


@pytest.fixture(scope='session')
def short_real(ds6):
    """30 s of Dataset 6 from 600 s with its real (sparse) measurements."""
    return ds6.slice(600, 30)


@pytest.fixture(scope='session')
def short_synth(short_real):
    """The same 30 s with synthetic inter-robot measurements at 1 Hz (m = 4 candidates)."""
    from dmv_sched.io.synthetic import synthesize_measurements

    return synthesize_measurements(short_real, 1.0, seed=3)


def pytest_runtest_logreport(report):
    """Collect the fuzz tests' accepted shares (from this process or an xdist worker)."""
    if report.when == 'call':
        _FUZZ_SHARES.extend(v for k, v in report.user_properties if k == 'dmv_fuzz_share')


def pytest_terminal_summary(terminalreporter):
    """The number of reruns (pytest-rerunfailures), also when 0; the fuzz tests' shares."""
    for line in _FUZZ_SHARES:
        terminalreporter.write_line(f'fuzz: {line}')
    reruns = terminalreporter.stats.get('rerun', [])
    names = sorted({r.nodeid for r in reruns})
    terminalreporter.write_line(
        f'dmv_sched: {len(reruns)} reruns' + (f' ({", ".join(names)})' if names else '')
    )
