"""Unicycle dead reckoning: propagate a belief with velocity readouts (v, w) over dt.

Symbols: x = [x, y, phi] the pose [m, m, rad]; u_m = [v, w] the odometry readout
(linear [m/s], angular [rad/s]); eta ~ N(0, Q) its noise; F = df/dx and G = df/du
the Jacobians; P the covariance. Euler step over dt [s] (seed paper Sec. IV, with its
y-equation's typo fixed: it writes x on the right-hand side)::

    x+   = x + dt v cos(phi)
    y+   = y + dt v sin(phi)
    phi+ = wrap(phi + dt w)

    F = [[1, 0, -dt v sin(phi)],      G = [[dt cos(phi), 0 ],
         [0, 1,  dt v cos(phi)],           [dt sin(phi), 0 ],
         [0, 0,  1            ]]           [0,           dt]]

    P+ = F P F^T + G Q G^T,   Q = diag(sigma_v^2, sigma_w^2)     (seed paper Eq. (2b))

Noise: sigma_v = max(alpha_v |v|, sigma_v_min), sigma_w = max(sigma_w0, alpha_w |w|).
The defaults are the seed paper's figures for UTIAS (sigma_v = 2.253 |v| m/s,
sigma_w = 0.587 rad/s); both are large, and a tuning from the data belongs with the
data (the fields are there for it).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from dmv_sched.core import _checks
from dmv_sched.core.angles import wrap_angle
from dmv_sched.core.belief import Belief
from dmv_sched.core.errors import CoreError


@dataclass(frozen=True)
class MotionNoise:
    """Odometry noise: sigma_v = max(alpha_v |v|, sigma_v_min), sigma_w = max(sigma_w, alpha_w |w|).

    Attributes:
        alpha_v: linear-speed noise per unit speed [(m/s)/(m/s)] (default 2.253, seed paper).
        sigma_w: floor of the angular-rate noise [rad/s] (default 0.587, seed paper).
        sigma_v_min: floor of the linear-speed noise [m/s] (default 0.0: none); a small
            value keeps a stationary robot's covariance growing.
        alpha_w: angular-rate noise per unit rate [(rad/s)/(rad/s)] (default 0.0).

    """

    alpha_v: float = 2.253
    sigma_w: float = 0.587
    sigma_v_min: float = 0.0
    alpha_w: float = 0.0

    def __post_init__(self) -> None:
        """Validate: every field finite and >= 0."""
        units = {'alpha_v': '1', 'sigma_w': 'rad/s', 'sigma_v_min': 'm/s', 'alpha_w': '1'}
        for name, unit in units.items():
            value = _checks.finite_scalar(name, getattr(self, name), unit)
            if value < 0.0:
                raise CoreError(f'{name} must be >= 0 [{unit}]; got {value!r}')
            object.__setattr__(self, name, value)

    def sigmas(self, v: float, w: float) -> tuple[float, float]:
        """(sigma_v [m/s], sigma_w [rad/s]) for the readout (v, w)."""
        return (
            max(self.alpha_v * abs(v), self.sigma_v_min),
            max(self.sigma_w, self.alpha_w * abs(w)),
        )


DEFAULT_MOTION_NOISE = MotionNoise()


def _pose(x: ArrayLike) -> NDArray[np.float64]:
    return _checks.vector('x', x, (3,), 'pose [x m, y m, yaw rad]')


def unicycle(x: ArrayLike, v: float, w: float, dt: float) -> NDArray[np.float64]:
    """Mean propagation f(x, [v, w]) over dt [s] (yaw wrapped), shape (3,)."""
    xx = _pose(x)
    v, w, dt = _readout(v, w, dt)
    phi = float(xx[2])
    return np.array(
        [
            xx[0] + dt * v * math.cos(phi),  # x+ = x + dt v cos(phi)
            xx[1] + dt * v * math.sin(phi),  # y+ = y + dt v sin(phi)
            wrap_angle(phi + dt * w),  # phi+ = wrap(phi + dt w)
        ]
    )


def _readout(v: object, w: object, dt: object) -> tuple[float, float, float]:
    vv = _checks.finite_scalar('v', v, 'm/s')
    ww = _checks.finite_scalar('w', w, 'rad/s')
    tt = _checks.finite_scalar('dt', dt, 's')
    if tt < 0.0:
        raise CoreError(f'dt must be >= 0 [s]; got {tt!r}; propagation runs forward in time')
    return vv, ww, tt


def motion_jacobians(
    x: ArrayLike, v: float, dt: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """F = df/dx (3, 3) and G = df/d[v, w] (3, 2) at pose ``x``, speed ``v`` [m/s], ``dt`` [s]."""
    xx = _pose(x)
    v, _, dt = _readout(v, 0.0, dt)
    c = math.cos(float(xx[2]))
    s = math.sin(float(xx[2]))
    F = np.array([[1.0, 0.0, -dt * v * s], [0.0, 1.0, dt * v * c], [0.0, 0.0, 1.0]])
    G = np.array([[dt * c, 0.0], [dt * s, 0.0], [0.0, dt]])
    return F, G


def motion_noise_cov(
    v: float, w: float, noise: MotionNoise = DEFAULT_MOTION_NOISE
) -> NDArray[np.float64]:
    """Q = diag(sigma_v^2, sigma_w^2) (2, 2) [m^2/s^2, rad^2/s^2] for the readout (v, w)."""
    v, w, _ = _readout(v, w, 0.0)
    sv, sw = noise.sigmas(v, w)
    return np.diag([sv * sv, sw * sw])


def propagate(
    belief: Belief, v: float, w: float, dt: float, noise: MotionNoise = DEFAULT_MOTION_NOISE
) -> Belief:
    """Propagate ``belief`` with the readout (v [m/s], w [rad/s]) over ``dt`` [s] >= 0.

    Returns a new Belief stamped ``belief.stamp_ns + round(dt * 1e9)``; ``dt = 0``
    returns ``belief`` itself. Seed paper Eq. (2): x+ = f(x, u_m), P+ = F P F^T + G Q G^T.
    """
    if not isinstance(belief, Belief):
        raise CoreError(f'belief must be a Belief; got {type(belief).__name__}')
    v, w, dt = _readout(v, w, dt)
    if dt == 0.0:
        return belief
    return _step(belief, v, w, dt, belief.stamp_ns + int(round(dt * 1e9)), noise)


def propagate_to(
    belief: Belief, v: float, w: float, stamp_ns: int, noise: MotionNoise = DEFAULT_MOTION_NOISE
) -> Belief:
    """Propagate ``belief`` to the time ``stamp_ns`` [ns] (>= belief.stamp_ns), stamped exactly."""
    if not isinstance(belief, Belief):
        raise CoreError(f'belief must be a Belief; got {type(belief).__name__}')
    if isinstance(stamp_ns, (bool, np.bool_)) or not isinstance(stamp_ns, (int, np.integer)):
        raise CoreError(f'stamp_ns must be an int of nanoseconds; got {stamp_ns!r}')
    if stamp_ns < belief.stamp_ns:
        raise CoreError(
            f'stamp_ns must be >= the belief stamp {belief.stamp_ns} ns; got {stamp_ns!r} '
            '(propagation runs forward in time)'
        )
    v, w, _ = _readout(v, w, 0.0)
    if stamp_ns == belief.stamp_ns:
        return belief
    return _step(belief, v, w, (int(stamp_ns) - belief.stamp_ns) * 1e-9, int(stamp_ns), noise)


def _step(
    belief: Belief, v: float, w: float, dt: float, stamp_ns: int, noise: MotionNoise
) -> Belief:
    x = belief.x
    phi = float(x[2])
    c = math.cos(phi)
    s = math.sin(phi)
    x_new = np.array([x[0] + dt * v * c, x[1] + dt * v * s, wrap_angle(phi + dt * w)])
    F = np.array([[1.0, 0.0, -dt * v * s], [0.0, 1.0, dt * v * c], [0.0, 0.0, 1.0]])
    sv, sw = noise.sigmas(v, w)
    G = np.array([[dt * c, 0.0], [dt * s, 0.0], [0.0, dt]])
    GQ = G * np.array([sv * sv, sw * sw])  # G Q with Q diagonal
    P = F @ belief.P @ F.T + GQ @ G.T  # P+ = F P F^T + G Q G^T
    P = 0.5 * (P + P.T)
    return Belief.unchecked(_checks.readonly(x_new), _checks.readonly(P), stamp_ns)
