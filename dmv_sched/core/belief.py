"""A robot's belief: planar pose estimate and its error covariance.

Symbols: x = [x, y, phi] (position [m], yaw [rad]); P = E[(x - x_hat)(x - x_hat)^T]
(3x3, m^2 / m rad / rad^2); stamp in int nanoseconds. The seed paper writes
bel = (x_hat, P) (Sec. II).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dmv_sched.core import _checks
from dmv_sched.core.errors import CoreError


@dataclass(frozen=True, eq=False)
class Belief:
    """Pose estimate ``x`` (3,) = [x m, y m, yaw rad], covariance ``P`` (3, 3), ``stamp_ns``.

    Construction validates: ``x`` finite of shape (3,); ``P`` finite, symmetric (to a
    relative 1e-9, then stored exactly symmetric) and positive definite; ``stamp_ns``
    a non-negative ``int``. Both arrays are copied to float64 and made read-only, so
    a Belief never changes. The yaw is kept as given (functions that need it wrapped
    wrap it). :meth:`unchecked` skips all of that for the hot loop.

    Attributes:
        x: state estimate, shape (3,), [m, m, rad].
        P: error covariance, shape (3, 3), [m^2, m^2, rad^2 on the diagonal].
        stamp_ns: time of validity, integer nanoseconds.

    """

    x: NDArray[np.float64]
    P: NDArray[np.float64]
    stamp_ns: int = 0

    def __post_init__(self) -> None:
        """Validate and freeze the fields."""
        x = _checks.vector('x', self.x, (3,), 'pose [x m, y m, yaw rad]').copy()
        P = _checks.covariance('P', self.P, (3,))
        stamp = self.stamp_ns
        if isinstance(stamp, (bool, np.bool_)) or not isinstance(stamp, (int, np.integer)):
            raise CoreError(
                f'stamp_ns must be an int of nanoseconds; got {stamp!r} '
                f'({type(stamp).__name__}); convert seconds with int(round(t * 1e9))'
            )
        if stamp < 0:
            raise CoreError(f'stamp_ns must be >= 0 [ns]; got {stamp!r}')
        object.__setattr__(self, 'x', _checks.readonly(x))
        object.__setattr__(self, 'P', _checks.readonly(P))
        object.__setattr__(self, 'stamp_ns', int(stamp))

    @classmethod
    def unchecked(cls, x: NDArray[np.float64], P: NDArray[np.float64], stamp_ns: int = 0) -> Belief:
        """Build a Belief without validation or copies (hot-loop path).

        The caller guarantees float64 arrays of shapes (3,) and (3, 3), ``P`` symmetric
        positive definite, and that neither array is modified afterwards.
        """
        self = object.__new__(cls)
        object.__setattr__(self, 'x', x)
        object.__setattr__(self, 'P', P)
        object.__setattr__(self, 'stamp_ns', stamp_ns)
        return self

    @classmethod
    def from_arrays(cls, x: ArrayLike, P: ArrayLike, stamp_ns: int = 0) -> Belief:
        """Validated construction from any array-likes (same as ``Belief(x, P, stamp_ns)``)."""
        return cls(np.asarray(x, dtype=np.float64), np.asarray(P, dtype=np.float64), stamp_ns)

    @property
    def trace(self) -> float:
        """The trace of P [m^2 + m^2 + rad^2]: the scalar metadata of the seed paper (Alg. 1)."""
        P = self.P
        return float(P[0, 0] + P[1, 1] + P[2, 2])

    @property
    def position(self) -> NDArray[np.float64]:
        """Position estimate [x, y] [m], shape (2,) (a read-only view)."""
        return self.x[:2]

    @property
    def yaw(self) -> float:
        """Yaw estimate [rad] as stored."""
        return float(self.x[2])

    def position_block(self) -> NDArray[np.float64]:
        """Position covariance P[:2, :2] [m^2], shape (2, 2) (a read-only view)."""
        return self.P[:2, :2]

    def __eq__(self, other: object) -> bool:
        """Equal when the stamps are equal and the arrays are equal element-wise."""
        if not isinstance(other, Belief):
            return NotImplemented
        return (
            self.stamp_ns == other.stamp_ns
            and np.array_equal(self.x, other.x)
            and np.array_equal(self.P, other.P)
        )
