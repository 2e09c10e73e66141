"""The DMV weight omega* = argmin over [0, 1] of logdet P(omega) (seed paper Eq. (6)).

Symbols: P_i the observer's covariance (3x3); H_i, H_j the measurement Jacobians
(:mod:`dmv_sched.core.measurement`); R the measurement noise (2x2); omega the DMV
weight; u = 1 - omega. Three 2x2 matrices carry everything::

    B = H_i P_i H_i^T    (what i's uncertainty does to the measurement)
    A = H_j P_j H_j^T    (what j's uncertainty does to it; PD for a non-zero range)
    R

P(omega), Eq. (5) of the seed paper, is
``(omega P_i^-1 + (1 - omega) H_i^T (A + (1 - omega) R)^-1 H_i)^-1``.

Reduction to a scalar function
------------------------------
The matrix determinant lemma, det(X + H^T Y H) = det X det(I + Y H X^-1 H^T), with
X = omega P_i^-1 and Y = (A/u + R)^-1, reduces logdet P to 2x2 determinants::

    logdet P(omega) = logdet P_i - log(1 - u) + log p(u) - log g(u)          (R1)
    p(u) = det(A + u R) / det R           = dA + tA u + u^2
    g(u) = det(omega A + u B + omega u R) / det R
         = (1 - u)^2 p(u) + (1 - u) u (c + tB u) + dB u^2

with five scalars of the pencil (A, B; R), computed once per candidate::

    tA = tr(R^-1 A),  dA = det A / det R,  tB = tr(R^-1 B),  dB = det B / det R,
    c  = tr(adj(A) B) / det R

(the last three lines follow in R-whitened coordinates, where adj(A + uI) = adj(A) + uI
for 2x2 matrices). An evaluation of (R1)'s first three u-derivatives costs ~60 flops
and no matrix inverse; P_i is never inverted.

Convexity, the end points and a bracket
---------------------------------------
P(omega)^-1 = omega P_i^-1 + H_i^T ((1 - omega)^-1 A + R)^-1 H_i. For any vector v,
v^T (X^-1 + Y^-1)^-1 v = min over a + b = v of (a^T X a + b^T Y b), a minimum of
functions affine in X; with X = (1 - omega) A^-1 and Y = R^-1 the middle factor is
therefore matrix-concave in omega, and so is P(omega)^-1. logdet is concave and
monotone on positive definite matrices, so logdet P(omega) = -logdet P(omega)^-1 is
**convex** on (0, 1]: one minimum, no local traps (checked numerically by a test).

* omega -> 0: P(0)^-1 = H_i^T (A + R)^-1 H_i has rank 2 < 3, so logdet P -> +inf and
  omega = 0 is never the answer.
* omega = 1: d logdet P / d omega = tr(A^-1 B) - 3 there, so omega* = 1 (j brings no
  information worth the discount of P_i; P+ = P_i, K = 0) exactly when
  tr(A^-1 B) = c / dA <= 3.
* Otherwise omega* is in (1/3, 1): writing M = omega A + u B + omega u R and
  N = A + u R, omega d logdet P / d omega = tr(M^-1 (B + omega^2 R)) -
  omega tr(N^-1 R) - 3 < 2/u - 3, because M >= u (B + omega R) and
  B + omega^2 R <= B + omega R bound the first trace by tr(I)/u = 2/u. The slope is
  therefore negative for u >= 2/3, and u* lies in (0, 2/3).

The search
----------
phi(u) = (R1) is convex with phi'(0) = 3 - c/dA < 0 < phi'(2/3). We solve phi'(u) = 0
by Halley's method (cubic convergence) with a bracket [lo, hi] kept from the signs
of phi': the first step from u = 0 is taken in u, the following ones in
s = u^-2, in which phi' is nearly affine when j is far more certain than i
(phi'(u) ~ C/u^2 - K; the landmark case, where u* ~ sqrt(dA) is tiny); a step that
leaves the bracket is replaced by bisection (geometric when hi > 4 lo). The
iteration stops when a step is below ``tol * u`` (:data:`OMEGA_TOL`). On 6,000 random
teammate and landmark geometries it needs 5 evaluations (median, counting the one at
omega = 1; mean 5.5) and at most 9, and u* is within 3e-11 (relative) of a
bracketing solver run to machine precision; tests check it against a dense grid of
Eq. (5) and bound the evaluations.

``solve_u`` runs on Python floats (one candidate: no numpy call overhead);
``solve_u_batch`` runs the same iteration vectorized over m candidates. Both share
:func:`phi_derivatives` and take the same steps, so they agree to the last bit, and
:func:`solve_u_many` picks the faster for the number of candidates: at the scheduler's
m = 4..32 numpy's per-call overhead (~90 calls per vectorized iteration) loses to a
plain loop, which costs ~1 us per candidate and iteration.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike

from dmv_sched.core import _checks
from dmv_sched.core.errors import CoreError

#: Upper end of the bracket for u* = 1 - omega* (omega* > 1/3 for a 3-state pose).
U_MAX = 2.0 / 3.0

#: Default stopping tolerance: the iteration stops after a Halley step below tol * u
#: (u = 1 - omega), and that last step is kept. Halley converges cubically, so the
#: result is far closer than tol: on 6,000 random cases the relative error of u* was
#: below 3e-11 (median 3e-15) for any tol <= 1e-4; 1e-8 costs ~0.3 evaluations more.
OMEGA_TOL = 1e-8

#: Iteration cap (never reached in practice: bisection alone gets 1e-10 in < 60).
MAX_EVALS = 80


def pencil_invariants(a11, a12, a22, b11, b12, b22, r11, r12, r22):
    """(tA, dA, tB, dB, c) of the symmetric 2x2 matrices A, B, R (floats or arrays).

    tA = tr(R^-1 A), dA = det A / det R, tB = tr(R^-1 B), dB = det B / det R,
    c = tr(adj(A) B) / det R. For symmetric 2x2 X, Y: tr(adj(X) Y) =
    x22 y11 + x11 y22 - 2 x12 y12.
    """
    idr = 1.0 / (r11 * r22 - r12 * r12)
    tA = (r22 * a11 + r11 * a22 - 2.0 * r12 * a12) * idr
    dA = (a11 * a22 - a12 * a12) * idr
    tB = (r22 * b11 + r11 * b22 - 2.0 * r12 * b12) * idr
    dB = (b11 * b22 - b12 * b12) * idr
    c = (a22 * b11 + a11 * b22 - 2.0 * a12 * b12) * idr
    return tA, dA, tB, dB, c


def phi_derivatives(u, tA, dA, tB, dB, c):
    """(phi', phi'', phi''') of phi(u) = logdet P(1 - u), Eq. (R1), at u (floats or arrays)."""
    w = 1.0 - u  # omega
    p = dA + u * (tA + u)  # p = dA + tA u + u^2
    p1 = tA + 2.0 * u  # p'
    s = c + u * tB  # s = c + tB u
    g = w * (w * p + u * s) + u * u * dB  # g = w^2 p + w u s + u^2 dB
    g1 = w * (w * p1 - 2.0 * p + u * tB) + (w - u) * s + 2.0 * u * dB  # g'
    g2 = 2.0 * (p - 2.0 * w * p1 + w * w - s + (w - u) * tB + dB)  # g''
    g3 = 6.0 * (p1 - 2.0 * w - tB)  # g'''
    iw = 1.0 / w
    ip = 1.0 / p
    ig = 1.0 / g
    a = p1 * ip  # (log p)'
    b1 = g1 * ig
    b2 = g2 * ig
    b3 = g3 * ig
    d1 = iw + a - b1  # phi' = 1/w + p'/p - g'/g
    d2 = iw * iw + 2.0 * ip - a * a - b2 + b1 * b1
    d3 = (
        2.0 * iw * iw * iw
        - 6.0 * a * ip
        + 2.0 * a * a * a
        - b3
        + 3.0 * b2 * b1
        - 2.0 * b1 * b1 * b1
    )
    return d1, d2, d3


def logdet_ratio(u, tA, dA, tB, dB, c):
    """Return logdet P(omega) - logdet P_i at u = 1 - omega, Eq. (R1) (floats or arrays)."""
    w = 1.0 - u
    p = dA + u * (tA + u)
    g = w * (w * p + u * (c + u * tB)) + u * u * dB
    return np.log(p) - np.log(g) - np.log(w)


def solve_u(tA: float, dA: float, tB: float, dB: float, c: float, tol: float = OMEGA_TOL):
    """u* = 1 - omega* for one candidate, on Python floats; returns (u*, n_evals)."""
    d1, d2, d3 = phi_derivatives(0.0, tA, dA, tB, dB, c)
    n = 1
    if not d1 < 0.0:  # tr(A^-1 B) <= 3: omega* = 1
        return 0.0, n
    lo, hi = 0.0, U_MAX
    den = 2.0 * d2 * d2 - d1 * d3  # Halley in u from u = 0
    u = -2.0 * d1 * d2 / den if den > 0.0 else -1.0
    while n < MAX_EVALS:
        if not lo < u < hi:  # safeguard: bisect (geometric over a wide bracket)
            if lo == 0.0:
                u = hi * 0.0625
            elif hi > 4.0 * lo:
                u = math.sqrt(lo * hi)
            else:
                u = 0.5 * (lo + hi)
        d1, d2, d3 = phi_derivatives(u, tA, dA, tB, dB, c)
        n += 1
        if d1 < 0.0:
            lo = u
        elif d1 > 0.0:
            hi = u
        else:
            break
        # Halley in s = u^-2: s+ = s - 2 F F_s / (2 F_s^2 - F F_ss), solved for u+
        den = 2.0 * d2 * d2 * u - d1 * (d3 * u + 3.0 * d2)
        num = den + 4.0 * d1 * d2
        u_new = u * math.sqrt(den / num) if den > 0.0 and num > 0.0 else -1.0
        if abs(u_new - u) <= tol * u or hi - lo <= tol * lo:
            if lo <= u_new <= hi:
                u = u_new
            break
        u = u_new
    return u, n


def solve_u_batch(tA, dA, tB, dB, c, tol: float = OMEGA_TOL):
    """:func:`solve_u` vectorized over candidates (arrays of shape (m,)); (u*, n_evals)."""
    with np.errstate(all='ignore'):
        d1, d2, d3 = phi_derivatives(np.zeros_like(tA), tA, dA, tB, dB, c)
        n = np.ones(tA.shape, dtype=np.int64)
        active = d1 < 0.0
        u = np.zeros_like(tA)
        if not active.any():
            return u, n
        den = 2.0 * d2 * d2 - d1 * d3
        u = np.where(active, np.where(den > 0.0, -2.0 * d1 * d2 / den, -1.0), 0.0)
        lo = np.zeros_like(tA)
        hi = np.full_like(tA, U_MAX)
        for _ in range(MAX_EVALS - 1):
            bad = active & ~((lo < u) & (u < hi))
            if bad.any():
                safe = np.where(
                    lo == 0.0,
                    hi * 0.0625,
                    np.where(hi > 4.0 * lo, np.sqrt(lo * hi), 0.5 * (lo + hi)),
                )
                u = np.where(bad, safe, u)
            d1, d2, d3 = phi_derivatives(u, tA, dA, tB, dB, c)
            n += active
            lo = np.where(active & (d1 < 0.0), u, lo)
            hi = np.where(active & (d1 > 0.0), u, hi)
            den = 2.0 * d2 * d2 * u - d1 * (d3 * u + 3.0 * d2)
            num = den + 4.0 * d1 * d2
            u_new = np.where((den > 0.0) & (num > 0.0), u * np.sqrt(den / num), -1.0)
            root = d1 == 0.0
            done = root | (np.abs(u_new - u) <= tol * u) | (hi - lo <= tol * lo)
            keep = root | ~((lo <= u_new) & (u_new <= hi))
            u = np.where(active, np.where(done & keep, u, u_new), u)
            active &= ~done
            if not active.any():
                break
    return u, n


#: Below this many candidates a Python loop of :func:`solve_u` beats :func:`solve_u_batch`:
#: numpy's ~0.5 us per call times ~90 calls per iteration outweighs ~1 us per candidate
#: and iteration in plain floats (measured crossover ~80 on the 2-core dev machine).
VECTOR_MIN_CANDIDATES = 64


def solve_u_many(tA, dA, tB, dB, c, tol: float = OMEGA_TOL):
    """u* and n_evals for arrays of candidates, by the faster driver for their number.

    Both drivers take the same steps, so the choice never changes a result.
    """
    if tA.shape[0] >= VECTOR_MIN_CANDIDATES:
        return solve_u_batch(tA, dA, tB, dB, c, tol=tol)
    cols = (v.tolist() for v in (tA, dA, tB, dB, c))
    out = [solve_u(*row, tol=tol) for row in zip(*cols, strict=True)]
    if not out:
        return np.zeros(0), np.zeros(0, dtype=np.int64)
    u, n = zip(*out, strict=True)
    return np.array(u), np.array(n, dtype=np.int64)


def _pencil_entries(name: str, value: ArrayLike, batch: bool):
    arr = _checks.as_array(name, value)
    if arr.shape[-2:] != (2, 2) or arr.ndim != (3 if batch else 2):
        want = '(m, 2, 2)' if batch else '(2, 2)'
        raise CoreError(f'{name} must have shape {want}; got shape {arr.shape}')
    if not np.isfinite(arr).all():
        raise CoreError(f'{name} must be finite; got {_checks._fmt(arr)}')
    return arr[..., 0, 0], 0.5 * (arr[..., 0, 1] + arr[..., 1, 0]), arr[..., 1, 1]


def omega_star(A: ArrayLike, B: ArrayLike, R: ArrayLike, *, tol: float = OMEGA_TOL):
    """omega* of Eq. (6) from the 2x2 A = H_j P_j H_j^T, B = H_i P_i H_i^T and R.

    Returns (omega*, n_evals). The inputs are assumed positive definite (as
    :func:`dmv_sched.core.dmv.dmv_update` guarantees); see the module docstring.
    """
    ent = [
        float(v)
        for name, m in (('A', A), ('B', B), ('R', R))
        for v in _pencil_entries(name, m, False)
    ]
    u, n = solve_u(*pencil_invariants(*ent), tol=tol)
    return 1.0 - u, n


def omega_star_batch(A: ArrayLike, B: ArrayLike, R: ArrayLike, *, tol: float = OMEGA_TOL):
    """omega* for m candidates: A, B, R of shape (m, 2, 2); returns (omegas (m,), n_evals (m,))."""
    ent = [v for name, m in (('A', A), ('B', B), ('R', R)) for v in _pencil_entries(name, m, True)]
    u, n = solve_u_many(*pencil_invariants(*ent), tol=tol)
    return 1.0 - u, n
