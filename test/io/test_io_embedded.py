"""The shipped copy of Dataset 6: identical to the shared data, cached and safely extracted."""

from __future__ import annotations

import io
import re
import tarfile
from pathlib import Path

import pytest

from dmv_sched.io.embedded import (
    ARCHIVE_NAME,
    archive_path,
    archive_sha256,
    default_dataset_path,
    extract_archive,
)
from dmv_sched.io.errors import DatasetError

from .conftest import SHARED_DS6


def test_archive_is_shipped_with_readme():
    path = archive_path()
    assert path.name == ARCHIVE_NAME and path.is_file()
    assert 2_000_000 < path.stat().st_size < 3_500_000
    readme = (path.parent / 'README.md').read_text()
    assert archive_sha256() in readme
    assert 'Leung' in readme and 'Barfoot' in readme and '969-974' in readme


@pytest.mark.skipif(not SHARED_DS6.is_dir(), reason=f'shared dataset copy {SHARED_DS6} absent')
def test_embedded_equals_shared_copy(ds6_dir: Path):
    shipped = sorted(p.name for p in ds6_dir.iterdir())
    shared = sorted(p.name for p in SHARED_DS6.iterdir())
    assert shipped == shared and len(shipped) == 17
    for name in shipped:
        assert (ds6_dir / name).read_bytes() == (SHARED_DS6 / name).read_bytes(), name


def test_extraction_is_cached_by_digest(tmp_path):
    first = default_dataset_path(tmp_path)
    marker = first.parent / '.complete'
    stamp = marker.stat().st_mtime_ns
    again = default_dataset_path(tmp_path)
    assert again == first and marker.stat().st_mtime_ns == stamp
    assert re.fullmatch(r'MRCLAM_Dataset6-[0-9a-f]{16}', first.parent.name)
    assert archive_sha256().startswith(first.parent.name.split('-')[1])
    # An interrupted extraction (no marker) is redone.
    marker.unlink()
    (first / 'Barcodes.dat').unlink()
    assert (default_dataset_path(tmp_path) / 'Barcodes.dat').is_file()
    assert not list(tmp_path.glob('.extract-*'))


def _archive(tmp_path: Path, members: list[tuple[tarfile.TarInfo, bytes]]) -> Path:
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode='w:xz') as tar:
        for info, data in members:
            info.size = len(data)
            tar.addfile(info, io.BytesIO(data) if data else None)
    path = tmp_path / 'Evil.tar.xz'
    path.write_bytes(buf.getvalue())
    return path


@pytest.mark.parametrize('name', ['../escape.txt', '/abs.txt', 'Other/x.txt', 'Evil/../../x'])
def test_unsafe_paths_are_refused(tmp_path, name):
    archive = _archive(tmp_path, [(tarfile.TarInfo(name), b'x')])
    with pytest.raises(DatasetError, match='refusing to extract'):
        extract_archive(archive, tmp_path / 'cache')
    assert not (tmp_path / 'escape.txt').exists() and not (tmp_path / 'x').exists()


def test_links_are_refused(tmp_path):
    link = tarfile.TarInfo('Evil/link')
    link.type = tarfile.SYMTYPE
    link.linkname = '/etc/passwd'
    archive = _archive(tmp_path, [(link, b'')])
    with pytest.raises(DatasetError, match="holds 'Evil/link'"):
        extract_archive(archive, tmp_path / 'cache')


def test_corrupt_or_missing_archive(tmp_path):
    bad = tmp_path / 'Bad.tar.xz'
    bad.write_bytes(b'not an archive')
    with pytest.raises(DatasetError, match='not a valid .tar.xz'):
        extract_archive(bad, tmp_path / 'cache')
    with pytest.raises(DatasetError, match='cannot be read'):
        extract_archive(tmp_path / 'gone.tar.xz', tmp_path / 'cache')
