"""Input validation shared by the core modules (private).

Every check raises :class:`~dmv_sched.core.errors.CoreError` with a message that
names the argument, quotes the value and says what to pass instead. The checks
return float64 arrays (never views of the caller's data when they symmetrize).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dmv_sched.core.errors import CoreError

#: Relative asymmetry tolerated in a covariance, |P - P^T| <= SYM_RTOL * max|P|;
#: what is accepted is stored exactly symmetric, (P + P^T) / 2.
SYM_RTOL = 1e-9

COV_UNITS = {
    2: '2x2, m^2',
    3: '3x3, m^2/rad^2',
}


def _fmt(value: object) -> str:
    """Short one-line rendering of an argument for an error message ('%.6g' entries)."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        return repr(value)
    if arr.size > 27:
        return np.array2string(arr, precision=4, separator=', ', threshold=9).replace('\n', '')

    def render(a: NDArray[np.float64]) -> str:
        if a.ndim == 0:
            return f'{float(a):.6g}'
        return '[' + ', '.join(render(b) for b in a) + ']'

    return render(arr)


def as_array(name: str, value: ArrayLike) -> NDArray[np.float64]:
    """``value`` as a float64 array, or a CoreError naming ``name``."""
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise CoreError(f'{name} must be numeric; got {value!r} ({err})') from err


def finite_scalar(name: str, value: object, unit: str) -> float:
    """``value`` as a finite float [unit]."""
    if isinstance(value, (bool, np.bool_)):
        raise CoreError(f'{name} must be a finite number [{unit}]; got {value!r}')
    try:
        out = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError) as err:
        raise CoreError(f'{name} must be a finite number [{unit}]; got {value!r}') from err
    if not math.isfinite(out):
        raise CoreError(f'{name} must be a finite number [{unit}]; got {value!r}')
    return out


def vector(name: str, value: ArrayLike, sizes: tuple[int, ...], what: str) -> NDArray[np.float64]:
    """A finite 1-D float64 vector whose length is one of ``sizes``."""
    arr = as_array(name, value)
    if arr.ndim != 1 or arr.shape[0] not in sizes:
        want = ' or '.join(str(s) for s in sizes)
        raise CoreError(
            f'{name} must have shape ({want},) ({what}); got shape {arr.shape}: {_fmt(arr)}'
        )
    if not all(map(math.isfinite, arr.tolist())):
        raise CoreError(f'{name} must be finite ({what}); got {_fmt(arr)}')
    return arr


def _pd_pivots(rows: list[list[float]]) -> bool:
    """True when the symmetric 2x2/3x3 matrix has positive LDL^T pivots (is PD)."""
    d1 = rows[0][0]
    if not d1 > 0.0:
        return False
    l10 = rows[1][0] / d1
    d2 = rows[1][1] - l10 * rows[1][0]
    if not d2 > 0.0:
        return False
    if len(rows) == 2:
        return True
    l20 = rows[2][0] / d1
    l21 = (rows[2][1] - l20 * rows[1][0]) / d2
    d3 = rows[2][2] - l20 * rows[2][0] - l21 * l21 * d2
    return d3 > 0.0


def covariance(name: str, value: ArrayLike, dims: tuple[int, ...]) -> NDArray[np.float64]:
    """A symmetric positive definite covariance of size ``dims`` (2 or 3), float64.

    Asymmetry up to ``SYM_RTOL`` (relative) is accepted and removed.
    """
    arr = as_array(name, value)
    n = arr.shape[0] if arr.ndim == 2 and arr.shape[0] == arr.shape[1] else -1
    if n not in dims:
        want = ' or '.join(f'({d}, {d})' for d in dims)
        units = ' or '.join(COV_UNITS[d] for d in dims)
        raise CoreError(
            f'{name} must have shape {want}; got shape {arr.shape}: {_fmt(arr)}; '
            f'pass a covariance ({units})'
        )
    rows = arr.tolist()
    if not all(map(math.isfinite, rows[0] + rows[1] + (rows[2] if n == 3 else []))):
        raise CoreError(
            f'{name} must be finite; got {_fmt(arr)}; pass a covariance ({COV_UNITS[n]})'
        )
    if n == 2:
        asym = abs(rows[0][1] - rows[1][0])
    else:
        asym = max(
            abs(rows[0][1] - rows[1][0]), abs(rows[0][2] - rows[2][0]), abs(rows[1][2] - rows[2][1])
        )
    scale = np.abs(arr).max() if asym > 0.0 else 0.0
    if asym > SYM_RTOL * scale:
        raise CoreError(
            f'{name} must be symmetric; got max |P - P^T| = {asym:.3g} (relative '
            f'{asym / scale:.3g} > {SYM_RTOL:g}) in {_fmt(arr)}; pass a covariance '
            f'({COV_UNITS[n]})'
        )
    if asym > 0.0:
        arr = 0.5 * (arr + arr.T)
        rows = arr.tolist()
    elif arr is value:
        arr = arr.copy()
    if not _pd_pivots(rows):
        eig = np.linalg.eigvalsh(arr)
        raise CoreError(
            f'{name} must be symmetric positive definite; got eigenvalues {_fmt(eig)}; '
            f'pass a covariance ({COV_UNITS[n]})'
        )
    return arr


def covariance_batch(name: str, value: ArrayLike, m: int, n: int) -> NDArray[np.float64]:
    """A stack of ``m`` symmetric positive definite ``n x n`` covariances, shape (m, n, n).

    Fast path for valid input (a handful of numpy calls); the per-matrix diagnosis
    runs only when something is wrong. Positive definiteness by Sylvester's criterion
    (leading principal minors > 0), which needs no division.
    """
    arr = as_array(name, value)
    if arr.shape != (m, n, n):
        raise CoreError(
            f'{name} must have shape ({m}, {n}, {n}); got shape {arr.shape}; pass {m} '
            f'covariances ({COV_UNITS[n]})'
        )
    if not math.isfinite(float(arr.sum())) and not np.isfinite(arr).all():
        bad = int(np.argwhere(~np.isfinite(arr))[0, 0])
        raise CoreError(f'{name}[{bad}] must be finite; got {_fmt(arr[bad])}')
    diff = arr - arr.swapaxes(1, 2)
    if diff.any():
        asym = np.abs(diff).max(axis=(1, 2))
        bad_sym = np.flatnonzero(asym > SYM_RTOL * np.abs(arr).max(axis=(1, 2)))
        if bad_sym.size:
            k = int(bad_sym[0])
            raise CoreError(
                f'{name}[{k}] must be symmetric; got max |P - P^T| = {asym[k]:.3g} in '
                f'{_fmt(arr[k])}; pass a covariance ({COV_UNITS[n]})'
            )
        arr = 0.5 * (arr + arr.swapaxes(1, 2))
    p00, p01, p11 = arr[:, 0, 0], arr[:, 0, 1], arr[:, 1, 1]
    minor2 = p00 * p11 - p01 * p01
    ok = (p00 > 0.0) & (minor2 > 0.0)
    if n == 3:
        p02, p12, p22 = arr[:, 0, 2], arr[:, 1, 2], arr[:, 2, 2]
        det = p22 * minor2 - p00 * p12 * p12 - p11 * p02 * p02 + 2.0 * p01 * p02 * p12
        ok &= det > 0.0
    if not ok.all():
        k = int(np.flatnonzero(~ok)[0])
        eig = np.linalg.eigvalsh(arr[k])
        raise CoreError(
            f'{name}[{k}] must be symmetric positive definite; got eigenvalues {_fmt(eig)}; '
            f'pass a covariance ({COV_UNITS[n]})'
        )
    return arr


def readonly(arr: NDArray[np.float64]) -> NDArray[np.float64]:
    """Mark ``arr`` read-only and return it."""
    arr.flags.writeable = False
    return arr
