"""Fixtures of the dmv_sched.io tests: the embedded Dataset 6 and small copies of it."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from dmv_sched.io.embedded import CACHE_ENV, default_dataset_path
from dmv_sched.io.utias import Dataset, load_dataset

#: The project's shared, read-only copy of Dataset 6 (absent on some machines).
SHARED_DS6 = Path('/work/shared/datasets/MRCLAM_Dataset6')


@pytest.fixture(scope='session', autouse=True)
def _private_cache(tmp_path_factory: pytest.TempPathFactory):
    """Extract the embedded dataset into a per-session cache, never the user's."""
    old = os.environ.get(CACHE_ENV)
    os.environ[CACHE_ENV] = str(tmp_path_factory.mktemp('cache'))
    yield
    if old is None:
        os.environ.pop(CACHE_ENV, None)
    else:
        os.environ[CACHE_ENV] = old


@pytest.fixture(scope='session')
def ds6_dir(_private_cache) -> Path:
    """Directory of the extracted embedded Dataset 6."""
    return default_dataset_path()


@pytest.fixture(scope='session')
def ds6(ds6_dir: Path) -> Dataset:
    """The full Dataset 6, loaded once."""
    return load_dataset(ds6_dir)


@pytest.fixture
def small_dir(ds6_dir: Path, tmp_path: Path) -> Path:
    """A copy of Dataset 6 cut to the first 200 lines of every file, to edit in tests."""
    out = tmp_path / 'MRCLAM_Small'
    out.mkdir()
    for src in sorted(ds6_dir.iterdir()):
        with src.open('rb') as fh:
            lines = [next(fh, b'') for _ in range(200)]
        (out / src.name).write_bytes(b''.join(lines))
    return out
