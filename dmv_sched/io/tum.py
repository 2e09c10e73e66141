"""Trajectories in the TUM RGB-D text format, which evo reads (``evo_ape tum GT EST``).

One pose per line: ``timestamp tx ty tz qx qy qz qw`` (seconds, metres, unit quaternion
x y z w), space-separated, ``#`` comments. The team is planar: z = 0 and the quaternion
is the rotation by yaw about z, (0, 0, sin(yaw/2), cos(yaw/2)). Timestamps are written
from int nanoseconds as ``SEC.NNNNNNNNN`` (exact in the file; a reader's float64 holds
them to ~0.1 us at epoch times). No ROS here.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from dmv_sched.io.errors import DatasetError

__all__ = ['read_tum', 'write_tum']


def write_tum(
    path: str | Path,
    stamps_ns: NDArray[np.int64],
    x: NDArray[np.float64],
    y: NDArray[np.float64],
    yaw: NDArray[np.float64],
    comment: str = '',
) -> int:
    """Write poses (stamps [ns], x, y [m], yaw [rad], equal lengths) to ``path``; rows written.

    Raises:
        DatasetError: lengths differ or a value is not finite (evo would read NaN silently).

    """
    t = np.asarray(stamps_ns, dtype=np.int64)
    cols = [np.asarray(v, dtype=float) for v in (x, y, yaw)]
    if any(c.shape != t.shape for c in cols):
        shapes = [t.shape, *(c.shape for c in cols)]
        raise DatasetError(f'{path}: stamps, x, y, yaw must have one shape; got {shapes}')
    bad = ~np.all(np.isfinite(np.stack(cols)), axis=0) if t.size else np.zeros(0, bool)
    if bad.any():
        k = int(np.argmax(bad))
        raise DatasetError(
            f'{path}: pose {k} at {t[k]} ns is not finite '
            f'({cols[0][k]!r}, {cols[1][k]!r}, {cols[2][k]!r}); drop it before writing'
        )
    half = 0.5 * cols[2]
    qz, qw = np.sin(half).tolist(), np.cos(half).tolist()
    xs, ys = cols[0].tolist(), cols[1].tolist()  # Python floats: repr is the shortest exact
    lines = [f'# {line}' for line in comment.splitlines()] if comment else []
    lines.append('# timestamp tx ty tz qx qy qz qw')
    for k in range(t.size):
        sec, nsec = divmod(int(t[k]), 1_000_000_000)
        lines.append(f'{sec}.{nsec:09d} {xs[k]!r} {ys[k]!r} 0.0 0.0 0.0 {qz[k]!r} {qw[k]!r}')
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text('\n'.join(lines) + '\n')
    return int(t.size)


def read_tum(path: str | Path) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """(stamps [ns], poses (n, 7): tx ty tz qx qy qz qw) of a TUM file.

    Raises:
        DatasetError: a line without 8 numbers (its number is named).

    """
    stamps, rows = [], []
    for n, line in enumerate(Path(path).read_text().splitlines(), 1):
        text = line.strip()
        if not text or text.startswith('#'):
            continue
        parts = text.split()
        try:
            if len(parts) != 8:
                raise ValueError(f'{len(parts)} fields')
            sec, _, frac = parts[0].partition('.')
            stamps.append(int(sec) * 1_000_000_000 + int((frac + '000000000')[:9]))
            rows.append([float(v) for v in parts[1:]])
        except ValueError as err:
            raise DatasetError(
                f'{path}:{n}: a TUM line is "timestamp tx ty tz qx qy qz qw"; got {text!r} ({err})'
            ) from err
    return np.array(stamps, dtype=np.int64), np.array(rows, dtype=float).reshape(-1, 7)
