"""Sequential DMV updates with several measurements in one time step (seed paper Eq. (7)).

Symbols as in :mod:`dmv_sched.core.dmv`. For measurements a = 1..N_z, in the given
order, (x, P)_a = DMV((x, P)_{a-1}, bel_{v(a)}, z_{v(a)}) with (x, P)_0 the propagated
prior (Bar-Shalom, Willett & Tian, *Tracking and Data Fusion*, 2011, p. 103). Each
update is gated first (:mod:`dmv_sched.core.gating`): a rejected measurement is counted
and skipped, never fused. The result depends on the order (DMV is not an exact
Kalman update); the scheduler chooses it.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dmv_sched.core import _checks
from dmv_sched.core.belief import Belief
from dmv_sched.core.dmv import DmvResult, dmv_update
from dmv_sched.core.errors import CoreError
from dmv_sched.core.gating import Gate, GateCovariance
from dmv_sched.core.omega import OMEGA_TOL

__all__ = ['Gate', 'GateCovariance', 'SequentialResult', 'sequential_update']


@dataclass(frozen=True)
class SequentialResult:
    """Outcome of :func:`sequential_update`.

    Attributes:
        x: final estimate, shape (3,) [m, m, rad].
        P: final covariance, shape (3, 3).
        results: one :class:`~dmv_sched.core.dmv.DmvResult` per measurement, in order
            (each computed from the belief the previous accepted ones left).
        n_accepted: measurements fused.
        n_gated: measurements rejected by the gate.

    """

    x: NDArray[np.float64]
    P: NDArray[np.float64]
    results: tuple[DmvResult, ...]
    n_accepted: int
    n_gated: int

    def belief(self, stamp_ns: int = 0) -> Belief:
        """The final estimate as a :class:`Belief` stamped ``stamp_ns`` (no copies)."""
        return Belief.unchecked(self.x, self.P, stamp_ns)


def sequential_update(
    x: ArrayLike,
    P: ArrayLike,
    updates: Iterable[tuple[ArrayLike, ArrayLike, ArrayLike, ArrayLike]],
    gate: Gate | None = None,
    *,
    omega_tol: float = OMEGA_TOL,
    check: bool = True,
) -> SequentialResult:
    """Chain DMV updates of (x, P) over ``updates`` = iterable of (x_j, P_j, z, R), Eq. (7).

    Args:
        x, P: the prior (3,) and (3, 3).
        updates: per measurement, j's estimate and covariance, the measurement and its
            noise covariance (as for :func:`~dmv_sched.core.dmv.dmv_update`).
        gate: applied to every measurement; None fuses all.
        omega_tol, check: as for :func:`~dmv_sched.core.dmv.dmv_update` (the
            intermediate beliefs are never re-validated).

    """
    if check:
        xx = _checks.vector('x', x, (3,), 'pose [x m, y m, yaw rad]')
        PP = _checks.covariance('P', P, (3,))
    else:
        xx = np.asarray(x, dtype=np.float64)
        PP = np.asarray(P, dtype=np.float64)
    results = []
    n_acc = n_gated = 0
    for a, item in enumerate(updates):
        try:
            x_j, P_j, z, R = item
        except (TypeError, ValueError) as err:
            raise CoreError(f'updates[{a}] must be a tuple (x_j, P_j, z, R); got {item!r}') from err
        try:
            res = dmv_update(xx, PP, x_j, P_j, z, R, omega_tol=omega_tol, gate=gate, check=check)
        except CoreError as err:
            raise CoreError(f'updates[{a}]: {err}') from err
        results.append(res)
        if res.accepted:
            n_acc += 1
            xx, PP = res.x, res.P
        else:
            n_gated += 1
    return SequentialResult(
        x=_checks.readonly(xx.copy()) if xx.flags.writeable else xx,
        P=_checks.readonly(PP.copy()) if PP.flags.writeable else PP,
        results=tuple(results),
        n_accepted=n_acc,
        n_gated=n_gated,
    )
