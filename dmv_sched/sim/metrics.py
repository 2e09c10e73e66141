"""Accuracy and consistency metrics over a team run, shared by the engine and the evaluator.

Estimates are sampled on a common grid: at grid time g the estimate is the latest
belief stamped at or before g (what a user subscribed to ``pose`` would hold), and
it is compared with ground truth interpolated at *that belief's* stamp. The
offline engine and the ROS evaluator node feed the same :class:`TrackRecorder`
and call the same :func:`team_metrics`, so their figures are comparable.

NEES (3-DOF): e^T P^-1 e with e = (x_gt - x, y_gt - y, wrap(yaw_gt - yaw)); for a
consistent filter it is chi-square with 3 dof, mean 3, and falls inside the 95%
band [chi2.ppf(0.025, 3), chi2.ppf(0.975, 3)] = [0.216, 9.348] 95% of the time.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.stats import chi2

NEES_BAND = (float(chi2.ppf(0.025, 3)), float(chi2.ppf(0.975, 3)))


@dataclass
class Track:
    """One robot's estimates on the grid: grid times, belief stamps, states, covariances."""

    grid_ns: NDArray[np.int64]
    stamp_ns: NDArray[np.int64]
    x: NDArray[np.float64]
    P: NDArray[np.float64]


class TrackRecorder:
    """Samples a stream of beliefs on a grid (latest belief at or before each grid time)."""

    def __init__(self, t0_ns: int, period_ns: int) -> None:
        """Grid times are t0 + k period, k >= 0."""
        if period_ns <= 0:
            raise ValueError(f'period_ns must be > 0; got {period_ns}')
        self.period_ns = int(period_ns)
        self._next = int(t0_ns)
        self._prev: tuple[int, NDArray, NDArray] | None = None
        self._g: list[int] = []
        self._s: list[int] = []
        self._x: list[NDArray] = []
        self._P: list[NDArray] = []

    def add(self, stamp_ns: int, x: NDArray, P: NDArray) -> None:
        """Record a belief (stamps must not decrease; an earlier one is ignored)."""
        if self._prev is not None and stamp_ns < self._prev[0]:
            return
        while self._next < stamp_ns:
            if self._prev is not None:
                self._emit(self._next)
            self._next += self.period_ns
        self._prev = (int(stamp_ns), x, P)

    def _emit(self, g: int) -> None:
        s, x, P = self._prev
        self._g.append(g)
        self._s.append(s)
        self._x.append(np.asarray(x, dtype=float))
        self._P.append(np.asarray(P, dtype=float))

    def __len__(self) -> int:
        """Grid samples emitted so far."""
        return len(self._g)

    def emitted(self, start: int = 0) -> Track:
        """The grid samples emitted so far from index ``start`` on (no tail is emitted)."""
        n = len(self._g) - start
        return Track(
            np.array(self._g[start:], dtype=np.int64),
            np.array(self._s[start:], dtype=np.int64),
            np.array(self._x[start:]).reshape(n, 3),
            np.array(self._P[start:]).reshape(n, 3, 3),
        )

    def finish(self, end_ns: int) -> Track:
        """Emit grid times up to ``end_ns`` with the last belief; return the track."""
        while self._prev is not None and self._next <= end_ns:
            self._emit(self._next)
            self._next += self.period_ns
        n = len(self._g)
        return Track(
            np.array(self._g, dtype=np.int64),
            np.array(self._s, dtype=np.int64),
            np.array(self._x).reshape(n, 3),
            np.array(self._P).reshape(n, 3, 3),
        )


GroundTruth = Callable[[int, NDArray[np.int64]], tuple[NDArray, NDArray, NDArray]]


def robot_errors(track: Track, gt: tuple[NDArray, NDArray, NDArray]) -> dict[str, NDArray]:
    """Errors of one track against ground truth at its belief stamps (NaN where GT is absent)."""
    gx, gy, gyaw = gt
    e = np.stack(
        [gx - track.x[:, 0], gy - track.x[:, 1], np.angle(np.exp(1j * (gyaw - track.x[:, 2])))],
        axis=1,
    )
    valid = np.all(np.isfinite(e), axis=1)
    nees = np.full(len(e), np.nan)
    if valid.any():
        ev = e[valid]
        sol = np.linalg.solve(track.P[valid], ev[..., None])[..., 0]  # P^-1 e
        nees[valid] = np.einsum('ni,ni->n', ev, sol)
    return {
        'pos_err': np.hypot(e[:, 0], e[:, 1]),
        'yaw_err': e[:, 2],
        'nees': nees,
        'trace': np.trace(track.P, axis1=1, axis2=2),
        'valid': valid,
    }


def team_metrics(tracks: Mapping[int, Track], ground_truth: GroundTruth) -> dict:
    """Per-robot and team RMSE, NEES and trace; time series on the grid.

    Returns a JSON-ready dict: ``rmse_position_m``, ``rmse_heading_rad``,
    ``nees_mean``, ``nees_in_band`` (team), ``per_robot`` {id: same keys +
    ``samples``}, and ``series`` (grid seconds from the first grid time, team RMSE
    over robots at each time, per-robot position error, NEES and trace).
    """
    per = {}
    errs = {}
    for rid, tr in sorted(tracks.items()):
        err = robot_errors(tr, ground_truth(rid, tr.stamp_ns))
        errs[rid] = err
        v = err['valid']
        per[rid] = _summary(err['pos_err'][v], err['yaw_err'][v], err['nees'][v])
        per[rid]['samples'] = int(v.sum())

    def pooled(key: str) -> NDArray:
        parts = [e[key][e['valid']] for e in errs.values()]
        return np.concatenate(parts) if parts else np.zeros(0)

    out = _summary(pooled('pos_err'), pooled('yaw_err'), pooled('nees'))
    out['per_robot'] = {str(k): v for k, v in per.items()}
    out['series'] = _series(tracks, errs)
    return out


def _summary(pos: NDArray, yaw: NDArray, nees: NDArray) -> dict:
    if len(pos) == 0:
        return {
            'rmse_position_m': None,
            'rmse_heading_rad': None,
            'nees_mean': None,
            'nees_in_band': None,
        }
    lo, hi = NEES_BAND
    return {
        'rmse_position_m': float(np.sqrt(np.mean(pos**2))),
        'rmse_heading_rad': float(np.sqrt(np.mean(yaw**2))),
        'nees_mean': float(np.mean(nees)),
        'nees_in_band': float(np.mean((nees >= lo) & (nees <= hi))),
    }


def _series(tracks: Mapping[int, Track], errs: Mapping[int, dict]) -> dict:
    """Team series on the union grid (robots share t0 and period in a run)."""
    if not tracks:
        return {}
    grids = sorted({int(g) for tr in tracks.values() for g in tr.grid_ns})
    if not grids:
        return {}
    index = {g: k for k, g in enumerate(grids)}
    n = len(grids)
    sq = np.zeros(n)
    cnt = np.zeros(n)
    robots = {}
    for rid, tr in tracks.items():
        e = errs[rid]
        k = np.array([index[int(g)] for g in tr.grid_ns], dtype=int)
        v = e['valid']
        np.add.at(sq, k[v], e['pos_err'][v] ** 2)
        np.add.at(cnt, k[v], 1)
        pe = np.full(n, np.nan)
        pe[k] = np.where(v, e['pos_err'], np.nan)
        ne = np.full(n, np.nan)
        ne[k] = e['nees']
        trc = np.full(n, np.nan)
        trc[k] = e['trace']
        robots[str(rid)] = {'pos_err': pe, 'nees': ne, 'trace': trc}
    with np.errstate(invalid='ignore'):
        team = np.where(cnt > 0, np.sqrt(sq / np.maximum(cnt, 1)), np.nan)
    t0 = grids[0]
    return {'t_s': (np.array(grids) - t0) * 1e-9, 'team_rmse_m': team, 'robots': robots}


#: ground-truth rows (stamp ns, x m, y m, yaw rad) of one robot, in arrival order
GroundTruthRows = list[tuple[int, float, float, float]]


class LiveScore:
    """Team RMSE and NEES-in-band over the grid samples scored so far, at a bounded cost.

    A live progress line must not rebuild the whole report (its cost grows with the run).
    :meth:`update` scores only the samples emitted since the previous call whose belief
    stamp ground truth already covers (so a sample's interpolation has both neighbours,
    as in the final report), against only the ground-truth rows from there on; the
    pooled figures then equal :func:`team_metrics`' over the same samples.
    """

    #: ground-truth rows kept before the scored position (arrival order may differ a little)
    MARGIN_ROWS = 50

    def __init__(self) -> None:
        """Nothing scored yet."""
        self.sq = 0.0
        self.samples = 0
        self.in_band = 0
        self._done: dict[int, int] = {}  # robot -> recorder samples scored
        self._gt_from: dict[int, int] = {}  # robot -> ground-truth row to start from

    def update(
        self, recorders: Mapping[int, TrackRecorder], gt_rows: Mapping[int, GroundTruthRows]
    ) -> None:
        """Score each robot's newly emitted samples that ground truth already covers."""
        lo, hi = NEES_BAND
        for rid, rec in recorders.items():
            rows = gt_rows.get(rid) or []
            k0 = self._done.get(rid, 0)
            if not rows or len(rec) <= k0:
                continue
            g0 = max(0, self._gt_from.get(rid, 0) - self.MARGIN_ROWS)
            window = sorted(rows[g0:])
            t = np.array([row[0] for row in window], dtype=np.int64)
            new = rec.emitted(k0)
            n = int(np.searchsorted(new.stamp_ns, t[-1], side='right'))  # covered samples
            if n == 0:
                continue
            track = Track(new.grid_ns[:n], new.stamp_ns[:n], new.x[:n], new.P[:n])
            a = np.array([row[1:] for row in window], dtype=float)
            gt = _interpolated(t, a, track.stamp_ns)
            err = robot_errors(track, gt)
            v = err['valid']
            self.sq += float(np.sum(err['pos_err'][v] ** 2))
            self.samples += int(v.sum())
            nees = err['nees'][v]
            self.in_band += int(np.sum((nees >= lo) & (nees <= hi)))
            self._done[rid] = k0 + n
            last = int(track.stamp_ns[-1])
            self._gt_from[rid] = g0 + int(np.searchsorted(t, last, side='right'))

    @property
    def rmse_position_m(self) -> float | None:
        """Pooled position RMSE [m] of the samples scored (None before any)."""
        return float(np.sqrt(self.sq / self.samples)) if self.samples else None

    @property
    def nees_in_band(self) -> float | None:
        """Share of the scored samples with NEES in :data:`NEES_BAND` (None before any)."""
        return self.in_band / self.samples if self.samples else None


def _interpolated(t: NDArray[np.int64], xyyaw: NDArray, at: NDArray[np.int64]):
    """Ground truth (rows at ``t``) interpolated at ``at``, as the dataset's ground truth is."""
    from dmv_sched.io.utias import RobotData

    f = np.zeros(0, dtype=np.float64)
    z = np.zeros(0, dtype=np.int64)
    data = RobotData(0, z, f, f, z, z, f, f, t, xyyaw[:, 0], xyyaw[:, 1], xyyaw[:, 2])
    return data.ground_truth_at(at)
