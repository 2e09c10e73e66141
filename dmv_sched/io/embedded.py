"""The copy of UTIAS MRCLAM Dataset 6 shipped with the package (the default data).

The archive ``dmv_sched/data/MRCLAM_Dataset6.tar.xz`` (see ``dmv_sched/data/README.md`` for
citation and source) is extracted once into a user cache directory, in a folder named after
the archive's SHA-256, so a changed archive never reuses a stale copy:

    $DMV_SCHED_CACHE_DIR, else $XDG_CACHE_HOME/dmv_sched, else ~/.cache/dmv_sched

Extraction is safe: only regular files and folders under ``MRCLAM_Dataset6/`` are written,
never links, devices or paths leaving the target; it goes to a temporary folder that is
renamed into place when complete, so an interrupted run leaves nothing half-written in use.
"""

from __future__ import annotations

import hashlib
import io
import os
import shutil
import tarfile
import tempfile
from pathlib import Path, PurePosixPath

from dmv_sched.io.errors import DatasetError

DATASET_NAME = 'MRCLAM_Dataset6'
ARCHIVE_NAME = f'{DATASET_NAME}.tar.xz'
CACHE_ENV = 'DMV_SCHED_CACHE_DIR'
#: Refuse archives that would unpack to more than this [bytes] (Dataset 6: 26 MB).
MAX_UNPACKED_BYTES = 256 * 2**20
_COMPLETE = '.complete'


def archive_path() -> Path:
    """Path of the shipped archive (it may be missing from a stripped installation)."""
    return Path(__file__).resolve().parents[1] / 'data' / ARCHIVE_NAME


def cache_root() -> Path:
    """User cache directory of dmv_sched (not created here)."""
    env = os.environ.get(CACHE_ENV)
    if env:
        return Path(env)
    xdg = os.environ.get('XDG_CACHE_HOME')
    base = Path(xdg) if xdg else Path.home() / '.cache'
    return base / 'dmv_sched'


def _read_archive(path: Path) -> bytes:
    try:
        return path.read_bytes()
    except OSError as err:
        msg = (
            f'the embedded dataset archive {str(path)!r} cannot be read ({err}); reinstall '
            'dmv_sched with its package data, or pass a dataset directory instead of "embedded"'
        )
        raise DatasetError(msg) from err


def archive_sha256(path: Path | None = None) -> str:
    """Hex SHA-256 of the archive."""
    return hashlib.sha256(_read_archive(path or archive_path())).hexdigest()


def default_dataset_path(cache_dir: str | Path | None = None) -> Path:
    """Directory of the extracted embedded Dataset 6, extracting it on first use.

    Args:
        cache_dir: cache directory to use instead of :func:`cache_root`.

    Raises:
        DatasetError: the archive is missing or corrupt, or the cache is not writable.

    """
    return extract_archive(archive_path(), Path(cache_dir) if cache_dir else cache_root())


def extract_archive(archive: Path, root: Path) -> Path:
    """Extract ``archive`` (a ``.tar.xz`` holding ``<name>/...``) under ``root``; cached."""
    data = _read_archive(archive)
    digest = hashlib.sha256(data).hexdigest()
    name = archive.name.removesuffix('.tar.xz')
    target = root / f'{name}-{digest[:16]}'
    if (target / _COMPLETE).is_file() and (target / name).is_dir():
        return target / name
    try:
        root.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix='.extract-', dir=root))
    except OSError as err:
        msg = (
            f'cannot create the cache directory {str(root)!r} ({err}); set {CACHE_ENV} to a '
            'writable directory'
        )
        raise DatasetError(msg) from err
    try:
        _safe_extract(data, archive, tmp, name)
        (tmp / _COMPLETE).write_text(f'{digest}\n', encoding='ascii')
        try:
            tmp.rename(target)
        except OSError:
            # Another process finished first, or a stale incomplete copy is in the way.
            if not (target / _COMPLETE).is_file():
                shutil.rmtree(target, ignore_errors=True)
                tmp.rename(target)
    except OSError as err:
        msg = f'cannot extract {str(archive)!r} into {str(root)!r}: {err}; set {CACHE_ENV}'
        raise DatasetError(msg) from err
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return target / name


def _safe_extract(data: bytes, archive: Path, dest: Path, name: str) -> None:
    try:
        tar = tarfile.open(fileobj=io.BytesIO(data), mode='r:xz')
    except (tarfile.TarError, EOFError, OSError) as err:
        msg = f'embedded archive {str(archive)!r} is not a valid .tar.xz ({err}); reinstall'
        raise DatasetError(msg) from err
    total = 0
    with tar:
        try:
            members = tar.getmembers()
        except (tarfile.TarError, EOFError, OSError) as err:
            msg = f'embedded archive {str(archive)!r} is corrupt ({err}); reinstall'
            raise DatasetError(msg) from err
        for member in members:
            path = PurePosixPath(member.name)
            if (
                path.is_absolute()
                or '..' in path.parts
                or not path.parts
                or path.parts[0] != name
                or not (member.isfile() or member.isdir())
            ):
                msg = (
                    f'embedded archive {str(archive)!r} holds {member.name!r}, which is not a '
                    f'plain file or folder under {name}/; refusing to extract it'
                )
                raise DatasetError(msg)
            out = dest.joinpath(*path.parts)
            if member.isdir():
                out.mkdir(parents=True, exist_ok=True)
                continue
            total += member.size
            if total > MAX_UNPACKED_BYTES:
                msg = f'embedded archive {str(archive)!r} unpacks to over {MAX_UNPACKED_BYTES} B'
                raise DatasetError(msg)
            out.parent.mkdir(parents=True, exist_ok=True)
            source = tar.extractfile(member)
            if source is None:  # pragma: no cover - regular files always have data
                continue
            with source, out.open('wb') as sink:
                shutil.copyfileobj(source, sink)
            out.chmod(0o644)
