"""Angle helpers.

Angles are in radians. The canonical interval is [-pi, pi): ``wrap_angle(pi)`` is
``-pi``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

TWO_PI = 2.0 * math.pi


def wrap_angle(a: ArrayLike) -> float | NDArray[np.float64]:
    """Wrap ``a`` [rad] into [-pi, pi), element-wise; values already there come back exactly.

    A Python or numpy scalar gives a ``float``; anything else gives a float64 array
    of the same shape. Non-finite values stay non-finite.
    """
    if isinstance(a, (float, int, np.floating, np.integer)):
        a = float(a)
        if -math.pi <= a < math.pi:
            return a  # already canonical: returned exactly
        if not math.isfinite(a):
            return float('nan')
        w = math.fmod(a + math.pi, TWO_PI)
        if w < 0.0:
            w += TWO_PI
        w -= math.pi
        # fmod is exact, but a + pi and w + 2 pi round; keep the half-open interval
        return -math.pi if w >= math.pi else w
    arr = np.asarray(a, dtype=np.float64)
    w = np.mod(arr + math.pi, TWO_PI) - math.pi
    # np.mod can round up to exactly 2 pi for a tiny negative argument
    w = np.where(w >= math.pi, w - TWO_PI, w)
    # values already in [-pi, pi) are returned exactly
    return np.where((arr >= -math.pi) & (arr < math.pi), arr, w)
