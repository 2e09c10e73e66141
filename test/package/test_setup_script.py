"""scripts/setup.sh stops early with a message naming what is missing."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
SETUP = REPO / 'scripts' / 'setup.sh'


def _bin_with(tmp_path: Path, *tools: str) -> Path:
    """A PATH folder holding only the named tools (links to the real ones)."""
    bindir = tmp_path / 'bin'
    bindir.mkdir()
    for tool in tools:
        real = shutil.which(tool)
        assert real, tool
        (bindir / tool).symlink_to(real)
    return bindir


def _run(tmp_path: Path, path: str, python: str) -> subprocess.CompletedProcess:
    env = {
        'PATH': path,
        'PYTHON': python,
        'DMV_SCHED_VENV': str(tmp_path / 'venv'),
        'HOME': str(tmp_path),
    }
    return subprocess.run(
        [shutil.which('bash'), str(SETUP)], env=env, capture_output=True, text=True, timeout=60
    )


def test_missing_python_is_named(tmp_path):
    res = _run(tmp_path, os.environ['PATH'], str(tmp_path / 'no-such-python'))
    assert res.returncode != 0
    assert 'no Python interpreter' in res.stderr and 'no-such-python' in res.stderr
    assert not (tmp_path / 'venv').exists()


def test_unsupported_python_is_named(tmp_path):
    fake = tmp_path / 'python3.9'
    fake.write_text('#!/bin/sh\necho 3.9\n')
    fake.chmod(0o755)
    res = _run(tmp_path, os.environ['PATH'], str(fake))
    assert res.returncode != 0
    assert 'Python 3.9' in res.stderr and 'not supported' in res.stderr
    assert '3.10-3.13' in res.stderr


def test_missing_cmake_is_named(tmp_path):
    bindir = _bin_with(tmp_path, 'dirname', 'make', 'cc', 'c++')
    res = _run(tmp_path, str(bindir), sys.executable)
    assert res.returncode != 0
    assert "'cmake' not found" in res.stderr


def test_missing_compiler_is_named(tmp_path):
    bindir = _bin_with(tmp_path, 'dirname', 'cmake', 'make', 'head', 'awk', 'sort')
    res = _run(tmp_path, str(bindir), sys.executable)
    assert res.returncode != 0
    assert "compiler 'cc' not found" in res.stderr


def test_second_run_is_a_fast_no_op():
    res = subprocess.run(['bash', str(SETUP)], capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    assert 'up to date' in res.stderr
