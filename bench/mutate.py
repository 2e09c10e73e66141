"""Mutation testing of the core math and the metrics against the fast suite (issue 18).

Run (not part of the suite, not a ``bench_*`` timing):

    nice -n 19 .venv/bin/python bench/mutate.py --jobs 2   # every target, prints the table
    nice -n 19 .venv/bin/python bench/mutate.py --only dmv  # modules whose path contains 'dmv'
    .venv/bin/python bench/mutate.py --list                  # the mutants, without running
    # a loaded machine: no call-trace run, the semantic mutants and 90 sampled ones
    nice -n 19 .venv/bin/python bench/mutate.py --static --jobs 3 --sample 90
    # the learned scheduler's hand-written mutants too
    nice -n 19 .venv/bin/python bench/mutate.py --with-learning --semantic-only --jobs 2

What it does. Each target module (``dmv_sched/core/*.py`` and the metrics module; with
``--with-learning`` also the learned scheduler's run time in dmv_sched/learning) is
parsed; every eligible site gives a mutant of one of the operators below, and the
hand-written semantic mutants of :data:`SEMANTIC` are added. The tests are issue 18's
fast suite (test/core, test/evaluation, test/learning; not slow). A call trace of the
unmutated suite, taken once, says which tests execute each line. By default the suite is
collected once and each mutant runs in a forked child of that session: the mutated
module is executed beside the loaded one and every function whose code differs gets the
mutated code object in place (so ``from .dmv import dmv_update`` elsewhere runs it too),
then the tests that executed the mutated lines run, fastest first, to the first failure
(no pytest start-up, no collection, no imports per mutant). Mutants outside function
bodies (constants, class bodies), in functions the collection itself ran, or that
cannot be patched exactly, run in a fresh import instead (``--fresh`` for all: a forked
child imports the mutated module in place of the file through an import hook; the
working tree is never written), and so do every survivor and ``--verify`` N killed
ones, whose two verdicts are printed side by side (the fresh one counts). A failing run
kills the mutant; a passing one is a survivor. With ``--static`` no call trace is taken:
each mutant runs its mirror test file, then test/core/test_core_references.py, then the
other files given, to the first failure (a run cut by ``--timeout`` is counted apart,
without a verdict). ``--sample N`` runs every semantic mutant and a seeded uniform
sample of N generated ones. Survivors listed in ``bench/mutants_equivalent.txt`` (key,
class, reason) are equivalent or harmless and leave the denominator; every other
survivor is a gap in the tests.

Operators (AST, one change per mutant): comparison at its boundary (< <=, > >=, ==
!=, is, in) and flipped (< >); arithmetic swaps (+ -, * /, ** *, @ *, // /); a dropped
term (a + b -> a, a - b -> a); a dropped unary minus or ``not``; ``and`` <-> ``or``;
numeric constants scaled (x -> 2x, 0 -> 1; integers n -> n - 1, 0 -> 1: off-by-one in
indices and slices); argmin <-> argmax, min <-> max, sin <-> cos, floor <-> ceil,
any <-> all; a dropped call (sqrt, abs, wrap_angle, log, exp, log1p) or transpose
(``.T``, ``swapaxes``); an ascending ranking reversed (``argsort()[::-1]``);
``+=`` <-> ``-=``; a deleted statement (item assignment, augmented assignment, call);
``True`` <-> ``False``. Strings, docstrings, annotations, decorators and ``raise``
statements (their messages) are never mutated.

Outside the normal suite and of ``make bench`` (it is not named ``bench_*.py``).
"""

from __future__ import annotations

import argparse
import ast
import copy
import gc
import importlib.abc
import importlib.util
import json
import os
import random
import signal
import sys
import time
import types
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
EQUIVALENT_FILE = REPO / 'bench' / 'mutants_equivalent.txt'
DEFAULT_TESTS = ('test/core', 'test/evaluation', 'test/learning')  # issue 18's fast suite
MARKER = 'not slow and not ros and not netns'
PRIORITY = ('dmv', 'omega', 'scheduling', 'motion', 'measurement', 'metrics', 'angles',
            'gating', 'sequential', 'belief', 'agent', '_checks')  # fmt: skip
NEVER = {'_fmt'}  # functions that only format error messages


LEARNING = ('features.py', 'rowfeatures.py', 'rowmodel.py', 'schedulers.py')


def default_targets(with_learning: bool = False) -> list[Path]:
    """dmv_sched/core/*.py (without __init__ and errors) and the metrics module.

    ``with_learning``: also the learned scheduler's run time (features, row algebra, row
    model and ranker, the scheduler factory) of dmv_sched/learning.
    """
    core = sorted(p for p in (REPO / 'dmv_sched' / 'core').glob('*.py'))
    core = [p for p in core if p.name not in ('__init__.py', 'errors.py')]
    metrics = sorted((REPO / 'dmv_sched').glob('**/metrics.py'))
    learning = [REPO / 'dmv_sched' / 'learning' / n for n in LEARNING] if with_learning else []
    return core + metrics + learning


# --- hand-written semantic mutants -------------------------------------------------
# (module path's tail, exact source text, replacement, what it models).
# The text must occur exactly once; a stale entry (code changed) is reported.
SEMANTIC = [
    (
        'core/dmv.py',
        'x_new = [x[a] + u * (Kt[a][0] * nu0 + Kt[a][1] * nu1) for a in range(3)]',
        'x_new = [x[a] + 0.5 * u * (Kt[a][0] * nu0 + Kt[a][1] * nu1) for a in range(3)]',
        'DMV state correction halved: x+ = x + K nu / 2',
    ),
    (
        'core/dmv.py',
        'nu1 = wrap_angle(zl[1] - math.atan2(dy, dx) + x[2])',
        'nu1 = zl[1] - math.atan2(dy, dx) + x[2]',
        'bearing innovation not wrapped',
    ),
    (
        'core/dmv.py',
        'x = prep.xi + K @ nu',
        'x = prep.xi - K @ nu',
        'independent update corrects with the wrong sign',
    ),
    (
        'core/dmv.py',
        'P = IKH @ prep.Pi @ IKH.T + K @ (A + Rm) @ K.T',
        'P = IKH @ prep.Pi @ IKH.T + K @ Rm @ K.T',
        "independent update forgets the teammate's covariance in the Joseph term",
    ),
    (
        'core/scheduling.py',
        "return merit.argsort(kind='stable').tolist(), merit\n\n\ndef position_seen",
        "return merit.argsort(kind='stable')[::-1].tolist(), merit\n\n\ndef position_seen",
        'sg ranks the worst candidate first',
    ),
    (
        'core/scheduling.py',
        'ang = own.x[2] + Z[:, 1]',
        'ang = own.x[2] - Z[:, 1]',
        'local_exact places the teammate with the bearing of the wrong sign',
    ),
    (
        'core/scheduling.py',
        "merit = _merit_true(own, candidates, X, P)\n        return merit.argsort(kind='stable')"
        '.tolist(), merit\n\n\nclass Learned',
        "merit = _merit_true(own, candidates, X, P)\n        return (-merit).argsort(kind='stable')"
        '.tolist(), merit\n\n\nclass Learned',
        'local_exact chooses the worst candidate (argmax)',
    ),
    (
        'core/scheduling.py',
        'P = pc[:, (0, 1, 1, 2)].reshape(-1, 2, 2)',
        'P = pc[:, (0, 1, 1, 2)].reshape(-1, 2, 2) * 0.5',
        'local_exact halves the teammate position covariance',
    ),
    (
        'core/scheduling.py',
        'if best is None or tr < best[1] - 1e-15:',
        'if best is None or tr > best[1] + 1e-15:',
        'optimal keeps the worst sequence',
    ),
    (
        'core/scheduling.py',
        'for perm in itertools.permutations(range(len(candidates)), q):',
        'for perm in itertools.combinations(range(len(candidates)), q):',
        'optimal tries subsets in one order only',
    ),
    (
        'core/omega.py',
        'if not d1 < 0.0:  # tr(A^-1 B) <= 3: omega* = 1\n        return 0.0, n',
        'if not d1 < 0.0:  # tr(A^-1 B) <= 3: omega* = 1\n        return 0.5, n',
        'omega* = 1/2 instead of 1 when the teammate brings nothing',
    ),
    (
        'core/omega.py',
        'U_MAX = 2.0 / 3.0',
        'U_MAX = 0.5',
        'bracket too narrow (omega* >= 1/2 assumed)',
    ),
    (
        'core/motion.py',
        'P = F @ belief.P @ F.T + GQ @ G.T  # P+ = F P F^T + G Q G^T',
        'P = F @ belief.P @ F.T + GQ @ G.T * 0.5  # P+ = F P F^T + G Q G^T',
        'process noise halved',
    ),
    (
        'core/motion.py',
        'x_new = np.array([x[0] + dt * v * c, x[1] + dt * v * s, wrap_angle(phi + dt * w)])',
        'x_new = np.array([x[0] + dt * v * c, x[1] + dt * v * c, wrap_angle(phi + dt * w)])',
        "the seed paper's y-equation typo (cos in y)",
    ),
    (
        'core/measurement.py',
        'out[..., 1] = wrap_angle(np.arctan2(dy, dx) - xi[..., 2])',
        'out[..., 1] = wrap_angle(np.arctan2(dx, dy) - xi[..., 2])',
        'atan2 arguments swapped',
    ),
    (
        'core/gating.py',
        'return -2.0 * math.log1p(-self.probability)',
        'return -math.log1p(-self.probability)',
        'chi-square(2) quantile without the factor 2',
    ),
    (
        'metrics.py',
        "'rmse_position_m': float(np.sqrt(np.mean(pos**2))),",
        "'rmse_position_m': float(np.mean(pos)),",
        'mean error reported as RMSE',
    ),
    (
        'metrics.py',
        'np.angle(np.exp(1j * (gyaw - track.x[:, 2])))',
        '(gyaw - track.x[:, 2])',
        'heading error not wrapped',
    ),
    (
        'metrics.py',
        'sol = np.linalg.solve(track.P[valid], ev[..., None])[..., 0]  # P^-1 e',
        'sol = (track.P[valid] @ ev[..., None])[..., 0]  # P^-1 e',
        'NEES with P instead of P^-1',
    ),
    (
        'metrics.py',
        'while self._next < stamp_ns:',
        'while self._next <= stamp_ns:',
        'recorder emits a grid time at a stamp with the older belief',
    ),
    (
        'metrics.py',
        'NEES_BAND = (float(chi2.ppf(0.025, 3)), float(chi2.ppf(0.975, 3)))',
        'NEES_BAND = (float(chi2.ppf(0.05, 3)), float(chi2.ppf(0.95, 3)))',
        'NEES band at 90% instead of 95%',
    ),
]


# Plausible bugs beyond the first list (issue 18's "semantic mutants of our own"): one
# per place where the math lives, each a slip a careful author could make.
SEMANTIC += [
    ('core/dmv.py', 'nu0 = zl[0] - r', 'nu0 = r - zl[0]', 'range innovation h - z'),
    (
        'core/dmv.py',
        'nu1 = wrap_angle(zl[1] - math.atan2(dy, dx) + x[2])',
        'nu1 = wrap_angle(zl[1] - math.atan2(dy, dx) - x[2])',
        "bearing innovation adds the observer's yaw with the wrong sign",
    ),
    (
        'core/dmv.py',
        'Kt = [((c0 * i11 + c1 * i12) * iw, (c0 * i12 + c1 * i22) * iw) for c0, c1 in prep.C]',
        'Kt = [((c0 * i11 + c1 * i12), (c0 * i12 + c1 * i22)) for c0, c1 in prep.C]',
        'gain from P_i instead of P_i / omega',
    ),
    (
        'core/dmv.py',
        'a22 = -sq * f1 + cq * f2',
        'a22 = sq * f1 + cq * f2',
        "teammate's bearing row of H_j with the wrong sign in A",
    ),
    (
        'core/dmv.py',
        'u = 1.0 - omega\n    iw = 1.0 / omega',
        'u = omega\n    iw = 1.0 / omega',
        'posterior with omega and 1 - omega swapped',
    ),
    (
        'core/dmv.py',
        'tr = ((IKH @ Pi) * IKH).sum(axis=(1, 2)) / omega',
        'tr = ((IKH @ Pi) * IKH).sum(axis=(1, 2))',
        'batch merit forgets the discount P_i / omega',
    ),
    (
        'core/dmv.py',
        'omega = np.where(stat <= gate.threshold, omega, 1.0)',
        'omega = np.where(stat >= gate.threshold, omega, 1.0)',
        'batch merit gates the wrong candidates',
    ),
    (
        'core/dmv.py',
        'if not stat <= gate.threshold:',
        'if not stat <= 2.0 * gate.threshold:',
        'gate twice as loose as its quantile',
    ),
    (
        'core/omega.py',
        'c = (a22 * b11 + a11 * b22 - 2.0 * a12 * b12) * idr',
        'c = (a22 * b11 + a11 * b22 + 2.0 * a12 * b12) * idr',
        'tr(adj(A) B) with the cross term of the wrong sign',
    ),
    (
        'core/omega.py',
        'd1 = iw + a - b1  # phi',
        'd1 = a - b1  # phi',
        "phi' without the -log(1 - u) term",
    ),
    (
        'core/omega.py',
        'if abs(u_new - u) <= tol * u or hi - lo <= tol * lo:',
        'if abs(u_new - u) <= 1e-2 * u or hi - lo <= tol * lo:',
        'omega search stops far too early (relative 1e-2)',
    ),
    (
        'core/motion.py',
        'F = np.array([[1.0, 0.0, -dt * v * s], [0.0, 1.0, dt * v * c], [0.0, 0.0, 1.0]])\n    sv',
        'F = np.array([[1.0, 0.0, dt * v * s], [0.0, 1.0, dt * v * c], [0.0, 0.0, 1.0]])\n    sv',
        'F[0, 2] with the wrong sign (propagation)',
    ),
    (
        'core/motion.py',
        'GQ = G * np.array([sv * sv, sw * sw])',
        'GQ = G * np.array([sv, sw])',
        'Q from standard deviations, not variances',
    ),
    (
        'core/motion.py',
        'P = F @ belief.P @ F.T + GQ @ G.T  # P+',
        'P = F @ belief.P @ F + GQ @ G.T  # P+',
        'F P F instead of F P F^T',
    ),
    (
        'core/motion.py',
        'max(self.alpha_v * abs(v), self.sigma_v_min)',
        'self.alpha_v * abs(v) + self.sigma_v_min',
        'speed noise floor added instead of taken as a floor',
    ),
    (
        'core/motion.py',
        'belief.stamp_ns + int(round(dt * 1e9))',
        'belief.stamp_ns + int(dt * 1e9)',
        'propagated stamp truncated instead of rounded',
    ),
    (
        'core/measurement.py',
        'H_j[..., 1, 0] = -dy / q',
        'H_j[..., 1, 0] = -dy / r',
        'bearing row of H divided by r instead of r^2',
    ),
    (
        'core/measurement.py',
        'H_i[..., 1, 2] = -1.0',
        'H_i[..., 1, 2] = 1.0',
        'd bearing / d yaw_i = +1',
    ),
    (
        'core/measurement.py',
        'out[..., 1] = wrap_angle(np.arctan2(dy, dx) - xi[..., 2])',
        'out[..., 1] = np.arctan2(dy, dx) - xi[..., 2]',
        'predicted bearing not wrapped',
    ),
    (
        'core/angles.py',
        'return -math.pi if w >= math.pi else w',
        'return w',
        'scalar wrap can return +pi (closed interval)',
    ),
    (
        'core/angles.py',
        'w = np.mod(arr + math.pi, TWO_PI) - math.pi',
        'w = np.fmod(arr + math.pi, TWO_PI) - math.pi',
        'vector wrap with fmod (keeps the sign: below -pi stays below)',
    ),
    (
        'core/gating.py',
        'return 1.0 if self.covariance is GateCovariance.PLAIN else 2.0',
        'return 1.0',
        'BOUND gate uses the PLAIN covariance',
    ),
    (
        'core/gating.py',
        '(s22 * nu0 * nu0 - 2.0 * s12 * nu0 * nu1 + s11 * nu1 * nu1)',
        '(s22 * nu0 * nu0 + 2.0 * s12 * nu0 * nu1 + s11 * nu1 * nu1)',
        'NIS with the cross term of the wrong sign',
    ),
    (
        'core/scheduling.py',
        "return list(np.argsort(merit, kind='stable')), merit",
        "return list(np.argsort(-merit, kind='stable')), merit",
        'metadata heuristic prefers the largest teammate trace',
    ),
    (
        'core/scheduling.py',
        '        return min(q, m)',
        '        return max(q, m)',
        'budget ignored (every candidate processed)',
    ),
    (
        'core/scheduling.py',
        'return [int(k) for k in self.rng.permutation(len(candidates))], None',
        'return list(range(len(candidates))), None',
        'random scheduler takes the candidates in order',
    ),
    (
        'core/scheduling.py',
        'key=lambda k: candidates[k].target_id), None',
        'key=lambda k: -candidates[k].target_id), None',
        "'all' in reverse id order",
    ),
    (
        'core/sequential.py',
        'xx, PP = res.x, res.P',
        'PP = res.P',
        'sequential update keeps the prior mean',
    ),
    (
        'core/agent.py',
        'best = self._cands[order[0]]',
        'best = self._cands[order[-1]]',
        'the step applies the last-ranked candidate',
    ),
    (
        'core/agent.py',
        '            return\n        self._own = Belief.unchecked(res.x, res.P, self.stamp_ns)\n'
        '        self._remaining -= 1',
        '        self._own = Belief.unchecked(res.x, res.P, self.stamp_ns)\n'
        '        self._remaining -= 1',
        'a gated candidate is fused (the gate is ignored) ',
    ),
    (
        'core/agent.py',
        'if self.stamp_ns - meta.stamp_ns > cfg.metadata_max_age_ns:',
        'if self.stamp_ns - meta.stamp_ns > 10 * cfg.metadata_max_age_ns:',
        'stale metadata accepted (age limit x10)',
    ),
    (
        'metrics.py',
        "'pos_err': np.hypot(e[:, 0], e[:, 1]),",
        "'pos_err': np.abs(e[:, 0]) + np.abs(e[:, 1]),",
        'position error as the L1 norm',
    ),
    (
        'metrics.py',
        "'nees_in_band': float(np.mean((nees >= lo) & (nees <= hi))),",
        "'nees_in_band': float(np.mean(nees <= hi)),",
        'NEES band without its lower edge',
    ),
    (
        'metrics.py',
        'team = np.where(cnt > 0, np.sqrt(sq / np.maximum(cnt, 1)), np.nan)',
        'team = np.where(cnt > 0, np.sqrt(sq / len(tracks)), np.nan)',
        'team RMSE series divided by all robots, not those with a sample',
    ),
    (
        'metrics.py',
        'valid = np.all(np.isfinite(e), axis=1)',
        'valid = np.isfinite(e[:, 0])',
        'samples with a NaN heading counted as valid',
    ),
]


# A third set (issue 18's reviewers' kinds of slip, written where the first two were not:
# swapped covariance blocks, units, frames, windows, the learned scheduler's features and
# rows). The learning ones apply with --with-learning.
SEMANTIC += [
    (
        'core/dmv.py',
        's11, s12, s22 = Q[0][0], Q[0][1], Q[1][1]',
        's11, s12, s22 = Q[1][1], Q[0][1], Q[0][0]',
        "teammate's x and y variances swapped in A = H_j P_j H_j^T",
    ),
    ('core/dmv.py', 'Q = Pj.tolist()', 'Q = Pi.tolist()', "A built from P_i's block, not P_j's"),
    (
        'core/dmv.py',
        'C = [[-c * row[0] - s * row[1], sq * row[0] - cq * row[1] - row[2]] for row in P]',
        'C = [[-c * row[0] - s * row[1], sq * row[0] - cq * row[1] + row[2]] for row in P]',
        'C = P_i H_i^T with d bearing / d yaw_i = +1',
    ),
    (
        'core/dmv.py',
        'dx = pj[0] - x[0]\n    dy = pj[1] - x[1]',
        'dx = x[0] - pj[0]\n    dy = x[1] - pj[1]',
        'relative position i - j instead of j - i',
    ),
    (
        'core/dmv.py',
        'w11, w12, w22 = a11 + u * r11, a12 + u * r12, a22 + u * r22',
        'w11, w12, w22 = a11 + r11, a12 + r12, a22 + r22',
        'Joseph term with A + R instead of A + u R',
    ),
    (
        'core/dmv.py',
        'IKH = _EYE3 - (u * Kt) @ H_i',
        'IKH = _EYE3 - Kt @ H_i',
        'batch merit: gain without the factor u',
    ),
    (
        'core/dmv.py',
        't11 = u * (b11 * iw + r11) + a11',
        't11 = u * (b11 + r11) + a11',
        "S(omega)'s range entry without B / omega",
    ),
    (
        'core/measurement.py',
        'H_j[..., 0, 1] = dy / r',
        'H_j[..., 0, 1] = dx / r',
        'range row of H with dx twice',
    ),
    (
        'core/measurement.py',
        'H_i[..., :, :2] = -H_j[..., :, :2]',
        'H_i[..., :, :2] = H_j[..., :, :2]',
        'H_i position block with the sign of H_j',
    ),
    (
        'core/measurement.py',
        'return np.diag([self.sigma_range**2, self.sigma_bearing**2])',
        'return np.diag([self.sigma_range, self.sigma_bearing])',
        'R from standard deviations, not variances',
    ),
    (
        'core/motion.py',
        'sv, sw = noise.sigmas(v, w)\n    G = np.array([[dt * c, 0.0], [dt * s, 0.0], [0.0, dt]])',
        'sv, sw = noise.sigmas(v, w)\n    G = np.array([[dt * s, 0.0], [dt * c, 0.0], [0.0, dt]])',
        'G with sin and cos swapped (propagation)',
    ),
    (
        'core/motion.py',
        'max(self.sigma_w, self.alpha_w * abs(w))',
        'min(self.sigma_w, self.alpha_w * abs(w))',
        'yaw-rate noise capped instead of floored',
    ),
    (
        'core/scheduling.py',
        'ang = own.x[2] + z[1]',
        'ang = own.x[2] - z[1]',
        'position_seen with the bearing of the wrong sign',
    ),
    (
        'core/scheduling.py',
        'X[:, 0] = own.x[0] + Z[:, 0] * np.cos(ang)\n'
        '        X[:, 1] = own.x[1] + Z[:, 0] * np.sin(ang)',
        'X[:, 0] = own.x[0] + Z[:, 0] * np.sin(ang)\n'
        '        X[:, 1] = own.x[1] + Z[:, 0] * np.cos(ang)',
        'local_exact places the teammate with x and y swapped',
    ),
    (
        'core/scheduling.py',
        'P = pc[:, (0, 1, 1, 2)].reshape(-1, 2, 2)',
        'P = pc[:, (2, 1, 1, 0)].reshape(-1, 2, 2)',
        'local_exact swaps Pxx and Pyy of the metadata',
    ),
    (
        'core/scheduling.py',
        'X = np.array([beliefs[c.target_id].x for c in candidates])\n'
        '        P = np.array([beliefs[c.target_id].P for c in candidates])',
        'X = np.array([beliefs[c.target_id].x for c in candidates])\n'
        '        P = np.array([beliefs[c.target_id].P for c in candidates])[::-1]',
        "sg pairs each candidate with another's covariance",
    ),
    (
        'core/scheduling.py',
        'x, P = res.x, res.P\n    return float(np.trace(P))',
        'P = res.P\n    return float(np.trace(P))',
        'sequential_trace keeps the prior mean (linearizes later updates at it)',
    ),
    (
        'core/scheduling.py',
        'rest = [k for k in range(len(candidates)) if k not in seq]\n'
        '        return list(seq) + rest',
        'rest = [k for k in range(len(candidates)) if k not in seq]\n'
        '        return rest + list(seq)',
        'optimal puts its sequence last',
    ),
    (
        'core/agent.py',
        'k = bisect.bisect_left(self._hist_t, t_ns) - 1',
        'k = bisect.bisect_right(self._hist_t, t_ns) - 1',
        'belief_at answers with the posterior at t (bel+ instead of bel-)',
    ),
    (
        'core/agent.py',
        'k = bisect.bisect_left(mds, t_ns, key=_stamp) - 1',
        'k = bisect.bisect_right(mds, t_ns, key=_stamp) - 1',
        'metadata stamped at t itself used at t (not strictly before)',
    ),
    (
        'core/agent.py',
        'horizon = t - self.config.history_ns',
        'horizon = t - self.config.history_ns // 1000',
        'history window in microseconds (1000x too short)',
    ),
    (
        'core/agent.py',
        'if late > cfg.late_tolerance_ns:',
        'if late > 1000 * cfg.late_tolerance_ns:',
        'late tolerance in the wrong unit (x1000)',
    ),
    (
        'core/agent.py',
        'self._remaining = scheduler.budget(cfg.q, len(cands))',
        'self._remaining = scheduler.budget(cfg.q, len(cands)) + 1',
        'one update more than the budget',
    ),
    (
        'core/gating.py',
        'return -2.0 * math.log1p(-self.probability)',
        'return -2.0 * math.log(self.probability)',
        'chi-square(2) quantile of 1 - p instead of p',
    ),
    (
        'metrics.py',
        "'rmse_heading_rad': float(np.sqrt(np.mean(yaw**2))),",
        "'rmse_heading_rad': float(np.mean(np.abs(yaw))),",
        'mean absolute heading error reported as RMSE',
    ),
    (
        'metrics.py',
        "'nees_mean': float(np.mean(nees)),",
        "'nees_mean': float(np.median(nees)),",
        'NEES median reported as the mean',
    ),
    (
        'metrics.py',
        "return {'t_s': (np.array(grids) - t0) * 1e-9,",
        "return {'t_s': (np.array(grids) - t0) * 1e-6,",
        'series time in ms, labelled s',
    ),
    (
        'metrics.py',
        "'trace': np.trace(track.P, axis1=1, axis2=2),",
        "'trace': np.trace(track.P[:, :2, :2], axis1=1, axis2=2),",
        'trace series without the heading variance',
    ),
    (
        'metrics.py',
        'NEES_BAND = (float(chi2.ppf(0.025, 3)), float(chi2.ppf(0.975, 3)))',
        'NEES_BAND = (float(chi2.ppf(0.025, 2)), float(chi2.ppf(0.975, 2)))',
        'NEES band of 2 degrees of freedom (position only) for a 3-state error',
    ),
    # the learned scheduler (``--with-learning``)
    (
        'learning/features.py',
        'theta = x[..., 2] + z[:, 1]',
        'theta = x[..., 2] - z[:, 1]',
        'line of sight with the bearing of the wrong sign (vectorized features)',
    ),
    (
        'learning/features.py',
        'theta = phi + zk[1]',
        'theta = phi - zk[1]',
        'line of sight with the bearing of the wrong sign (single-belief features)',
    ),
    (
        'learning/features.py',
        'll = mean + dev\n    aa = mean - dev',
        'll = mean - dev\n    aa = mean + dev',
        'along and across the line of sight swapped (vectorized)',
    ),
    (
        'learning/features.py',
        'lp = c * b0 + s * b1\n        ap = c * b1 - s * b0',
        'lp = c * b1 + s * b0\n        ap = c * b0 - s * b1',
        'position-heading correlations with x and y swapped (single-belief)',
    ),
    (
        'learning/features.py',
        'out[:, 7] = np.log(z[:, 0])',
        'out[:, 7] = np.log(z[:, 0] ** 2)',
        'log of the squared range as the log range',
    ),
    (
        'learning/features.py',
        'cols = (1, 2, 8, 11, 12) if pc else (1, 2, 8, 11)',
        'cols = (1, 2, 11, 12) if pc else (1, 2, 11)',
        'R00 not divided by r^2 in the single-belief los_n12 builder',
    ),
    (
        'learning/rowfeatures.py',
        "q(B.pos, 'Paa', [(1.0, mean, '1'), (-1.0, half, 'c2'), (-1.0, a01, 's2')])",
        "q(B.pos, 'Paa', [(1.0, mean, '1'), (-1.0, half, 'c2'), (1.0, a01, 's2')])",
        'P_aa with the cross term of the wrong sign (row algebra)',
    ),
    (
        'learning/rowfeatures.py',
        'theta = rows[:, 2:3] + rows[:, 13:14]',
        'theta = rows[:, 2:3] - rows[:, 13:14]',
        'row algebra: line of sight with the bearing of the wrong sign',
    ),
    (
        'learning/rowfeatures.py',
        'out[:, 12:14] = np.asarray(z, dtype=np.float64).reshape(-1, 2)',
        'out[:, 12:14] = np.asarray(z, dtype=np.float64).reshape(-1, 2)[:, ::-1]',
        'rows with range and bearing swapped',
    ),
    (
        'learning/rowmodel.py',
        'out += (z[0], z[1], r00, 0.5 * (r01 + r10), r11)',
        'out += (z[0], z[1], r11, 0.5 * (r01 + r10), r00)',
        'hot-path rows with R00 and R11 swapped',
    ),
    (
        'learning/rowmodel.py',
        'out += (c.position_cov[0], c.position_cov[1], c.position_cov[2])',
        'out += (c.position_cov[2], c.position_cov[1], c.position_cov[0])',
        'hot-path rows with the teammate Pxx and Pyy swapped',
    ),
    (
        'learning/rowmodel.py',
        "merit = trace.copy()\n            return merit.argsort(kind='stable').tolist(), merit",
        "merit = trace.copy()\n            return (-merit).argsort(kind='stable').tolist(), merit",
        'dnn chooses the largest predicted trace (argmax)',
    ),
    (
        'learning/rowmodel.py',
        "return meta.argsort(kind='stable').tolist(), trace",
        "return (-meta).argsort(kind='stable').tolist(), trace",
        "guard's metadata fallback prefers the largest teammate trace",
    ),
    (
        'learning/rowmodel.py',
        'ang = own.x[2] + Z[:, 1]\n    X = np.stack',
        'ang = own.x[2] - Z[:, 1]\n    X = np.stack',
        "guard's local_exact fallback with the bearing of the wrong sign",
    ),
    (
        'learning/schedulers.py',
        'meta.append(_as_list(m) if pc else m)',
        'meta.append(_as_list(m)[::-1] if pc else m)',
        'v1 surrogate fed the position_cov metadata in reverse order',
    ),
]


# --- mutant generation --------------------------------------------------------------

CMP_BOUNDARY = {
    ast.Lt: ast.LtE,
    ast.LtE: ast.Lt,
    ast.Gt: ast.GtE,
    ast.GtE: ast.Gt,
    ast.Eq: ast.NotEq,
    ast.NotEq: ast.Eq,
    ast.Is: ast.IsNot,
    ast.IsNot: ast.Is,
    ast.In: ast.NotIn,
    ast.NotIn: ast.In,
}
CMP_FLIP = {ast.Lt: ast.Gt, ast.LtE: ast.GtE, ast.Gt: ast.Lt, ast.GtE: ast.LtE}
BINOP = {
    ast.Add: ast.Sub,
    ast.Sub: ast.Add,
    ast.Mult: ast.Div,
    ast.Div: ast.Mult,
    ast.Pow: ast.Mult,
    ast.MatMult: ast.Mult,
    ast.FloorDiv: ast.Div,
}
AUG = {ast.Add: ast.Sub, ast.Sub: ast.Add, ast.Mult: ast.Div, ast.Div: ast.Mult}
NAME_SWAP = {
    'argmin': 'argmax',
    'argmax': 'argmin',
    'min': 'max',
    'max': 'min',
    'amin': 'amax',
    'amax': 'amin',
    'minimum': 'maximum',
    'maximum': 'minimum',
    'sin': 'cos',
    'cos': 'sin',
    'floor': 'ceil',
    'ceil': 'floor',
    'any': 'all',
    'all': 'any',
}
DROP_CALL = {'sqrt', 'abs', 'wrap_angle', 'log', 'exp', 'log1p', 'swapaxes'}


def _call_name(node: ast.AST) -> str | None:
    if isinstance(node, ast.Call):
        f = node.func
        if isinstance(f, ast.Name):
            return f.id
        if isinstance(f, ast.Attribute):
            return f.attr
    return None


@dataclass
class Site:
    """One mutation site: the node's walk index, the operator, a description."""

    index: int
    op: str
    variant: int
    line: int
    func: str
    before: str
    after: str
    span: tuple[int, int]


def _stmt_span(node: ast.AST, parents: dict[int, ast.AST]) -> tuple[int, int]:
    """Lines of the statement holding ``node`` (a compound statement: its header only)."""
    n = node
    while n is not None and not isinstance(n, ast.stmt):
        n = parents.get(id(n))
    if n is None:
        return (getattr(node, 'lineno', 0), getattr(node, 'end_lineno', 0))
    body = getattr(n, 'body', None)
    if isinstance(body, list) and body and n is not node:
        return (n.lineno, max(n.lineno, body[0].lineno - 1))
    return (n.lineno, n.end_lineno)


def _skip_ids(tree: ast.AST) -> set[int]:
    """ids of nodes never mutated: docstrings, strings, annotations, decorators, raises."""
    skip: set[int] = set()

    def mark(node):
        for n in ast.walk(node):
            skip.add(id(n))

    for node in ast.walk(tree):
        if isinstance(node, (ast.Raise, ast.JoinedStr, ast.Assert)):
            mark(node)
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            for d in node.decorator_list:
                mark(d)
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                if node.returns is not None:
                    mark(node.returns)
                for a in node.args.args + node.args.kwonlyargs + node.args.posonlyargs:
                    if a.annotation is not None:
                        mark(a.annotation)
                if node.name in NEVER:
                    mark(node)
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                mark(body[0])
        elif isinstance(node, ast.AnnAssign):
            mark(node.annotation)
        elif isinstance(node, ast.Module):
            body = node.body
            if body and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                mark(body[0])
        elif isinstance(node, ast.Call) and _call_name(node) in ('TypeVar', 'NamedTuple'):
            mark(node)
        elif isinstance(node, ast.ImportFrom) or isinstance(node, ast.Import):
            mark(node)
    return skip


def _parents(tree: ast.AST) -> dict[int, ast.AST]:
    out = {}
    for node in ast.walk(tree):
        for child in ast.iter_child_nodes(node):
            out[id(child)] = node
    return out


def _enclosing(node: ast.AST, parents: dict[int, ast.AST]) -> ast.AST | None:
    """The innermost function definition around ``node`` (None at module/class level)."""
    n = parents.get(id(node))
    while n is not None:
        if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)):
            return n
        n = parents.get(id(n))
    return None


def _qualname(node: ast.AST, parents: dict[int, ast.AST]) -> str:
    names = []
    n = node
    while n is not None:
        if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.append(n.name)
        n = parents.get(id(n))
    return '.'.join(reversed(names)) or '<module>'


def _ops(node: ast.AST, parents: dict[int, ast.AST]):
    """Yield (op, variant, replacement-builder) for ``node``; the builder mutates in place."""
    if isinstance(node, ast.Compare) and len(node.ops) == 1:
        t = type(node.ops[0])
        if t in CMP_BOUNDARY:
            yield 'cmp', 0, lambda n: n.ops.__setitem__(0, CMP_BOUNDARY[t]())
        if t in CMP_FLIP:
            yield 'cmp_flip', 0, lambda n: n.ops.__setitem__(0, CMP_FLIP[t]())
    elif isinstance(node, ast.BinOp):
        t = type(node.op)
        if t in BINOP:
            yield 'binop', 0, lambda n: setattr(n, 'op', BINOP[t]())
        if t in (ast.Add, ast.Sub):
            yield 'drop_term', 0, lambda n: ('replace', n.left)
    elif isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.Not)):
        if not (isinstance(node.op, ast.USub) and isinstance(node.operand, ast.Constant)):
            yield 'unary', 0, lambda n: ('replace', n.operand)
    elif isinstance(node, ast.BoolOp):
        other = ast.Or if isinstance(node.op, ast.And) else ast.And
        yield 'boolop', 0, lambda n: setattr(n, 'op', other())
    elif isinstance(node, ast.Constant) and not isinstance(node.value, str):
        v = node.value
        if isinstance(v, bool):
            yield 'bool', 0, lambda n: setattr(n, 'value', not v)
        elif isinstance(v, int):
            new = v - 1 if v >= 1 else v + 1
            parent = parents.get(id(node))
            if isinstance(parent, ast.UnaryOp) and isinstance(parent.op, ast.USub):
                new = v + 1  # -1 -> -2 (not -0)
            yield 'const', 0, lambda n: setattr(n, 'value', new)
        elif isinstance(v, float):
            yield 'const', 0, lambda n: setattr(n, 'value', 2.0 * v if v != 0.0 else 1.0)
    elif isinstance(node, ast.Call):
        name = _call_name(node)
        if name in NAME_SWAP:
            new = NAME_SWAP[name]

            def swap(n, new=new):
                if isinstance(n.func, ast.Name):
                    n.func.id = new
                else:
                    n.func.attr = new

            yield 'call_swap', 0, swap
        if name in DROP_CALL and node.args and not node.keywords:
            yield 'drop_call', 0, lambda n: ('replace', n.args[0])
        if name == 'argsort':
            yield (
                'reverse_rank',
                0,
                lambda n: (
                    'replace',
                    ast.Subscript(
                        value=n,
                        slice=ast.Slice(None, None, ast.UnaryOp(ast.USub(), ast.Constant(1))),
                        ctx=ast.Load(),
                    ),
                ),
            )
    elif isinstance(node, ast.Attribute) and node.attr == 'T' and isinstance(node.ctx, ast.Load):
        yield 'transpose', 0, lambda n: ('replace', n.value)
    elif isinstance(node, ast.AugAssign) and type(node.op) in AUG:
        t = type(node.op)
        yield 'augassign', 0, lambda n: setattr(n, 'op', AUG[t]())
    if isinstance(node, (ast.AugAssign, ast.Assign, ast.Expr)) and _deletable(node):
        yield 'delete', 1, lambda n: ('replace', ast.Pass())


def _deletable(node: ast.AST) -> bool:
    if isinstance(node, ast.AugAssign):
        return True
    if isinstance(node, ast.Assign):
        return all(isinstance(t, ast.Subscript) for t in node.targets)
    if isinstance(node, ast.Expr):
        return isinstance(node.value, ast.Call)
    return False


def _replace(tree: ast.AST, target: ast.AST, new: ast.AST) -> None:
    for parent in ast.walk(tree):
        for name, value in ast.iter_fields(parent):
            if value is target:
                setattr(parent, name, new)
                return
            if isinstance(value, list):
                for k, item in enumerate(value):
                    if item is target:
                        value[k] = new
                        return
    raise RuntimeError('node not found')


def sites(source: str) -> list[Site]:
    """Every mutation site of ``source``, in a deterministic order."""
    tree = ast.parse(source)
    skip = _skip_ids(tree)
    parents = _parents(tree)
    out = []
    for k, node in enumerate(ast.walk(tree)):
        if id(node) in skip:
            continue
        for op, variant, build in _ops(node, parents):
            before = ast.unparse(node)
            work = copy.deepcopy(node)  # the description only; mutate() builds the tree
            res = build(work)
            if isinstance(res, tuple) and res and res[0] == 'replace':
                work = res[1]
            after = ast.unparse(ast.fix_missing_locations(work))
            enc = _enclosing(node, parents)
            func = _qualname(enc, parents) if enc is not None else '<module>'
            out.append(
                Site(k, op, variant, getattr(node, 'lineno', 0), func, before, after,
                     _stmt_span(node, parents))
            )  # fmt: skip
    return out


def mutate(source: str, index: int, op: str):
    """(mutated module AST, the node after mutation) for site ``index``/``op``."""
    tree = ast.parse(source)
    parents = _parents(tree)
    for k, node in enumerate(ast.walk(tree)):
        if k != index:
            continue
        for name, _variant, build in _ops(node, parents):
            if name != op:
                continue
            work = node
            res = build(work)
            if isinstance(res, tuple) and res and res[0] == 'replace':
                _replace(tree, node, res[1])
                work = res[1]
            ast.fix_missing_locations(tree)
            return tree, work
    raise KeyError((index, op))


# --- running ------------------------------------------------------------------------


@dataclass
class Mutant:
    """One mutant to run."""

    key: str
    module: str  # dotted name
    path: str  # relative path
    func: str
    line: int
    desc: str
    span: tuple[int, int] = (0, 0)
    site: tuple[int, str] | None = None  # (walk index, operator): the tree is built lazily
    original: str = ''  # the module's source when the mutants were built (shared string)
    source: str | None = None
    outcome: str = ''
    seconds: float = 0.0
    tests_run: int = 0
    extra: dict = field(default_factory=dict)


class _Finder(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Serves the mutated code for one module name (in the forked child only)."""

    def __init__(self, name: str, path: str, code) -> None:
        self.name, self.path, self.code = name, path, code

    def find_spec(self, fullname, path=None, target=None):
        if fullname != self.name:
            return None
        return importlib.util.spec_from_file_location(fullname, self.path, loader=self)

    def create_module(self, spec):
        return None

    def exec_module(self, module):
        exec(self.code, module.__dict__)


def _module_name(path: Path) -> str:
    return '.'.join(path.relative_to(REPO).with_suffix('').parts)


def _pytest_args(tests: list[str], extra: list[str]) -> list[str]:
    return [*tests, '-m', MARKER, '-q', '-p', 'no:cacheprovider', '--no-header', *extra]


def _spawn(fn) -> int:
    """Fork a child that runs ``fn`` (stdout/stderr to /dev/null, own process group)."""
    pid = os.fork()
    if pid == 0:
        try:
            os.setpgid(0, 0)
            _die_with_parent()
            gc.freeze()  # the runner's heap (every mutant's AST) is never scanned again
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, 1)
            os.dup2(devnull, 2)
            code = fn()
        except BaseException:  # noqa: BLE001 - any failure of the child is a kill
            code = 99
        os._exit(int(code) if isinstance(code, int) else 99)
    return pid


def _die_with_parent() -> None:
    """Linux: the child gets SIGKILL when the runner dies (no orphaned test runs)."""
    try:
        import ctypes

        ctypes.CDLL(None).prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _kill(pid: int) -> None:
    try:
        os.killpg(pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    os.waitpid(pid, 0)


def _child(fn, timeout: float) -> tuple[int, float]:
    """Run ``fn`` in a forked child; (exit code, seconds); -9 after ``timeout`` s."""
    began = time.monotonic()
    pid = _spawn(fn)
    while True:
        done, status = os.waitpid(pid, os.WNOHANG)
        if done:
            return os.waitstatus_to_exitcode(status), time.monotonic() - began
        if time.monotonic() > began + timeout:
            _kill(pid)
            return -9, time.monotonic() - began
        time.sleep(0.02)


def coverage_map(targets: list[Path], tests: list[str], out: Path) -> dict:
    """Run the fast suite once, unmutated, recording which tests execute which lines."""
    wanted = {str(p) for p in targets}

    def run():
        import pytest

        hits: dict[str, set] = defaultdict(set)
        durations: dict[str, float] = {}
        state = {'test': None}

        def local(frame, event, arg):
            if event == 'line':
                hits[f'{frame.f_code.co_filename}:{frame.f_lineno}'].add(state['test'])
            return local

        def tracer(frame, event, arg):
            if event == 'call' and state['test'] is not None:
                f = frame.f_code.co_filename
                if f in wanted:
                    hits[f'{f}:{frame.f_code.co_firstlineno}'].add(state['test'])
                    return local
            return None

        collect_calls: set[str] = set()

        def profiler(frame, event, arg):
            if event == 'call':
                f = frame.f_code.co_filename
                if f in wanted and frame.f_code.co_name != '<module>':
                    collect_calls.add(f'{f}:{_plain_qualname(frame.f_code)}')

        class Plugin:
            @pytest.hookimpl(hookwrapper=True)
            def pytest_collection(self, session):
                # product code run at import of a test module (parametrize lists, module
                # constants): an in-process mutant could not reach what it computed
                sys.setprofile(profiler)
                try:
                    yield
                finally:
                    sys.setprofile(None)

            @pytest.hookimpl(hookwrapper=True)
            def pytest_runtest_protocol(self, item, nextitem):
                state['test'] = item.nodeid
                began = time.perf_counter()
                sys.settrace(tracer)
                try:
                    yield
                finally:
                    sys.settrace(None)
                    durations[item.nodeid] = time.perf_counter() - began
                    state['test'] = None

        code = pytest.main(_pytest_args(tests, ['-p', 'no:randomly']), plugins=[Plugin()])
        out.write_text(
            json.dumps({'code': int(code), 'hits': {k: sorted(v) for k, v in hits.items()},
                        'durations': durations, 'collect_calls': sorted(collect_calls)})
        )  # fmt: skip
        return 0

    rc, secs = _child(run, 3600)
    data = json.loads(out.read_text())
    if data['code'] != 0:
        sys.exit(f'the unmutated fast suite fails (pytest exit {data["code"]}); fix it first')
    data['seconds'] = secs
    return data


def _plain_qualname(code) -> str:
    """A code object's qualified name without ``<locals>`` (the form :func:`_qualname` gives)."""
    q = getattr(code, 'co_qualname', code.co_name)
    return '.'.join(p for p in q.split('.') if p != '<locals>')


def _called_at_collection(m: Mutant, cov: dict) -> bool:
    """Did collecting the tests run ``m``'s function (so a patched copy comes too late)?"""
    f = f'{REPO / m.path}:'
    for call in cov.get('collect_calls', ()):
        if call.startswith(f):
            q = call[len(f) :]
            if q == m.func or q.startswith(m.func + '.'):
                return True
    return False


# --- in-process mutants: collect once, fork per mutant, patch the code objects --------


class _NoPatch(Exception):  # noqa: N818 - a signal, not an error
    """The mutant cannot be applied to the loaded module in place (run it fresh)."""


def _function_table(ns: dict, modname: str, filename: str) -> dict:
    """qualified name -> function object, for the functions ``filename`` defines in ``ns``.

    Module-level functions, methods (also static/class methods, properties, and what
    decorators wrap) of the module's classes, recursively; generated code (dataclass
    methods) is left out, it is rebuilt only by a fresh import.
    """
    out: dict = {}

    def add(f) -> None:
        for _ in range(8):
            if isinstance(f, (staticmethod, classmethod)):
                f = f.__func__
                continue
            if isinstance(f, property):
                for g in (f.fget, f.fset, f.fdel):
                    if g is not None:
                        add(g)
                return
            if isinstance(f, types.FunctionType) and f.__code__.co_filename == filename:
                out.setdefault(_plain_qualname(f.__code__), f)
            w = getattr(f, '__wrapped__', None)
            if w is None or w is f:
                return
            f = w

    seen: set[int] = set()

    def walk(cls) -> None:
        if id(cls) in seen:
            return
        seen.add(id(cls))
        for v in list(vars(cls).values()):
            if isinstance(v, type) and getattr(v, '__module__', None) == modname:
                walk(v)
            else:
                add(v)

    for v in list(ns.values()):
        if isinstance(v, type) and getattr(v, '__module__', None) == modname:
            walk(v)
        else:
            add(v)
    return out


def _same(a, b) -> bool:
    try:
        return bool(a == b)
    except Exception:  # noqa: BLE001 - e.g. numpy arrays among the defaults
        return a is b


def patch_in_place(module, code) -> int:
    """Give the loaded ``module``'s functions the mutated module's code; how many changed.

    The mutated module is executed into a scratch namespace; every function whose code or
    defaults differ gets the new ``__code__`` (and defaults) in place, so each reference
    already taken (``from .dmv import dmv_update`` elsewhere, a test module's import, a
    bound method) runs the mutant. Raises :class:`_NoPatch` where that cannot be exact.
    """
    filename = module.__file__
    ns = {
        '__name__': module.__name__,
        '__file__': filename,
        '__package__': module.__package__,
        '__spec__': module.__spec__,
        '__builtins__': __builtins__,
    }
    exec(code, ns)
    old = _function_table(vars(module), module.__name__, filename)
    new = _function_table(ns, module.__name__, filename)
    if set(old) != set(new):
        raise _NoPatch(f'functions differ: {sorted(set(old) ^ set(new))}')
    changed = 0
    for q, nf in new.items():
        of = old[q]
        same_code = of.__code__ == nf.__code__
        if (
            same_code
            and _same(of.__defaults__, nf.__defaults__)
            and _same(of.__kwdefaults__, nf.__kwdefaults__)
        ):
            continue
        if of.__code__.co_freevars != nf.__code__.co_freevars:
            raise _NoPatch(f'{q}: free variables differ')
        of.__code__ = nf.__code__
        of.__defaults__ = nf.__defaults__
        of.__kwdefaults__ = nf.__kwdefaults__
        changed += 1
    if not changed:
        raise _NoPatch('no function changed')
    return changed


NO_PATCH = 77  # exit code of an in-process child that could not apply its mutant


def _inproc_code(m: Mutant):
    if m.site is not None:
        tree, _ = mutate(m.original, *m.site)
        return compile(tree, str(REPO / m.path), 'exec')
    return compile(m.source, str(REPO / m.path), 'exec')


def start_inproc(m: Mutant, items: list) -> int:
    """Fork a child of the collected session that patches ``m`` in and runs ``items``."""
    code = _inproc_code(m)

    def run():
        from _pytest.runner import runtestprotocol

        mod = sys.modules.get(m.module)
        if mod is None:  # not imported by the collection: the first import gets the mutant
            sys.meta_path.insert(0, _Finder(m.module, str(REPO / m.path), code))
        else:
            try:
                patch_in_place(mod, code)
            except _NoPatch:
                return NO_PATCH
        for k, item in enumerate(items):
            nxt = items[k + 1] if k + 1 < len(items) else None
            reports = runtestprotocol(item, log=False, nextitem=nxt)
            if any(r.failed for r in reports):
                return 1
        return 0

    m.tests_run = len(items)
    return _spawn(run)


def _index(cov: dict) -> dict[str, dict[int, list[str]]]:
    """file -> line -> tests that executed it."""
    out: dict[str, dict[int, list[str]]] = defaultdict(dict)
    for key, tests in cov['hits'].items():
        f, _, line = key.rpartition(':')
        out[f][int(line)] = tests
    return out


def _func_spans(tree: ast.AST) -> dict[str, tuple[int, int, int]]:
    """qualified name -> (first line with decorators, last line, first line of the body)."""
    spans = {}
    parents = _parents(tree)
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            start = min([node.lineno] + [d.lineno for d in node.decorator_list])
            spans[_qualname(node, parents)] = (start, node.end_lineno, node.body[0].lineno)
    return spans


def select_tests(m: Mutant, index: dict, spans: dict) -> list[str] | None:
    """Tests that executed the mutated lines, fastest first; None: no test did.

    Module- and class-level code runs at import (before any test): every test that
    executed a line of the module is selected.
    """
    lines = index.get(str(REPO / m.path), {})
    lo, hi = m.span
    chosen = {t for ln in range(lo, hi + 1) for t in lines.get(ln, ())}
    if not chosen and m.func != '<module>' and m.func in spans:
        # a def line (a default value) is never a line event, and a decorated function's
        # call event names its first decorator: take the tests that ran the function
        flo, fhi, body = spans[m.func]
        if lo >= body:  # a statement of the body that no test ran
            return None
        chosen = {t for ln in range(flo, fhi + 1) for t in lines.get(ln, ())}
        return sorted(chosen) or None
    if not chosen:
        chosen = {t for ts in lines.values() for t in ts}
    return sorted(chosen)


def build_mutants(targets: list[Path]) -> tuple[list[Mutant], dict, list[str]]:
    """All AST and semantic mutants of ``targets``; also each file's function spans."""
    mutants, spans, stale = [], {}, []
    for path in targets:
        rel = str(path.relative_to(REPO))
        source = path.read_text()
        tree = ast.parse(source)
        spans[rel] = _func_spans(tree)
        seen: dict[str, int] = defaultdict(int)
        for s in sites(source):
            base = f'{rel}:{s.func}:{s.op}:{s.before} -> {s.after}'
            seen[base] += 1
            key = base if seen[base] == 1 else f'{base} #{seen[base]}'
            mutants.append(
                Mutant(
                    key,
                    _module_name(path),
                    rel,
                    s.func,
                    s.line,
                    f'{s.op}: {s.after}',
                    span=s.span,
                    site=(s.index, s.op),
                    original=source,
                )  # fmt: skip
            )
        for srel, old, new, desc in SEMANTIC:
            if not rel.endswith(srel):
                continue
            if source.count(old) != 1:
                stale.append(f'{rel}: {desc} (the text occurs {source.count(old)} times)')
                continue
            msrc = source.replace(old, new)
            line = source[: source.index(old)].count('\n') + 1
            mtree = ast.parse(msrc)
            parents = _parents(mtree)
            func = '<module>'
            for node in ast.walk(mtree):
                if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                    if node.lineno <= line <= node.end_lineno:
                        q = _qualname(node, parents)
                        if len(q) >= len(func) or func == '<module>':
                            func = q
            mutants.append(
                Mutant(f'{rel}:{func}:semantic:{desc}', _module_name(path), rel, func, line,
                       f'semantic: {desc}', span=(line, line + old.count('\n')), source=msrc)
            )  # fmt: skip
    return mutants, spans, stale


def static_tests(m: Mutant, tests: list[str]) -> list[str]:
    """Test files for ``m`` without a call trace: its mirror file, the references, the rest."""
    files = []
    for t in tests:
        p = REPO / t
        found = sorted(str(f.relative_to(REPO)) for f in p.glob('test_*.py'))
        files += found if p.is_dir() else [t]
    parts = Path(m.path).with_suffix('').parts
    first = [f'test/{parts[1]}/test_{parts[1]}_{parts[-1]}.py', 'test/core/test_core_references.py']
    first = [f for f in first if f in files]
    return first + [f for f in files if f not in first]


def stages(m: Mutant, tests: list[str]) -> list[list[str]]:
    """The cheap tests first (test/core and the module's mirror test file), then the rest.

    Most mutants die in the first stage, which collects a few light test files; only
    its survivors pay for collecting the engine, learning and CLI tests.
    """
    parts = Path(m.path).with_suffix('').parts  # dmv_sched, layer, ..., stem
    mirror = f'test/{parts[1]}/test_{parts[1]}_{parts[-1]}.py'
    first = [t for t in tests if t.startswith('test/core/') or t.startswith(mirror)]
    rest = [t for t in tests if t not in set(first)]
    return [s for s in (first, rest) if s]


def _by_file(m: Mutant, tests: list[str]) -> list[list[str]]:
    """The stages; node ids (a call-trace selection) one test file at a time.

    Each file is collected only when the files before it passed: most mutants die in the
    first one, and collecting one file costs a fraction of collecting all the selected.
    """
    out = []
    for stage in stages(m, tests):
        if not all('::' in t for t in stage):
            out.append(stage)
            continue
        files: dict[str, list[str]] = {}
        for t in stage:
            files.setdefault(t.split('::', 1)[0], []).append(t)
        out += list(files.values())
    return out


def start_mutant(m: Mutant, tests: list[str]) -> int:
    """Fork a child running ``tests`` (in stages, stopping at a failure) against ``m``."""
    if m.site is not None:
        tree, _ = mutate(m.original, *m.site)
        code = compile(tree, str(REPO / m.path), 'exec')
    else:
        code = compile(m.source, str(REPO / m.path), 'exec')

    def run():
        import pytest

        sys.meta_path.insert(0, _Finder(m.module, str(REPO / m.path), code))
        for stage in _by_file(m, tests):
            rc = int(pytest.main(_pytest_args(stage, ['-x', '-p', 'no:randomly'])))
            if rc not in (0, 5):  # 5: every test of the stage deselected
                return rc
        return 0

    m.tests_run = len(tests)
    return _spawn(run)


def finish_mutant(m: Mutant, rc: int, seconds: float) -> None:
    """Set the outcome from the child's exit code (-9: killed by the timeout)."""
    m.seconds = seconds
    if rc == 0:
        m.outcome = 'survived'
    elif rc == 5:
        m.outcome = 'uncovered'
    else:
        m.outcome = 'killed'
        if rc == -9:
            m.extra['timeout'] = True


def load_equivalent() -> dict[str, tuple[str, str]]:
    """key -> (class, reason) from bench/mutants_equivalent.txt (``key | class | reason``)."""
    out = {}
    if EQUIVALENT_FILE.exists():
        for raw in EQUIVALENT_FILE.read_text().splitlines():
            if not raw.strip() or raw.startswith('#'):
                continue
            key, cls, reason = (p.strip() for p in raw.split(' | ', 2))
            out[key] = (cls, reason)
    return out


def preload() -> None:
    """Import the heavy third-party modules once, before forking (never dmv_sched)."""
    import numpy  # noqa: F401
    import pytest  # noqa: F401
    import scipy.optimize  # noqa: F401
    import scipy.stats  # noqa: F401

    for name in ('hypothesis', 'onnxruntime', 'sklearn.neural_network', 'matplotlib.pyplot'):
        try:
            importlib.import_module(name)
        except ImportError:
            pass
    assert not any(k.startswith('dmv_sched') for k in sys.modules), 'dmv_sched imported'


def table(mutants: list[Mutant], equivalent: dict) -> str:
    """The killed/survived table per module and in total."""
    rows = defaultdict(lambda: defaultdict(int))
    for m in mutants:
        r = rows[m.path]
        r['total'] += 1
        if m.outcome == 'killed':
            r['killed'] += 1
        elif m.outcome == 'timeout':
            r['timeout'] += 1
        elif m.key in equivalent:
            r['equivalent'] += 1
        else:
            r['survived'] += 1
    lines = [
        f'{"module":44} {"mutants":>7} {"killed":>6} {"equiv.":>6} {"surv.":>5} {"t/o":>4} '
        f'{"score":>6}',
    ]
    tot = defaultdict(int)
    for path in sorted(rows):
        r = rows[path]
        for k, v in r.items():
            tot[k] += v
        lines.append(_row(path, r))
    lines.append(_row('total', tot))
    return '\n'.join(lines)


def _row(name, r) -> str:
    denom = r['total'] - r['equivalent'] - r['timeout']
    score = f'{100.0 * r["killed"] / denom:5.1f}%' if denom else '   - '
    return (
        f'{name:44} {r["total"]:7d} {r["killed"]:6d} {r["equivalent"]:6d} {r["survived"]:5d} '
        f'{r["timeout"]:4d} {score:>6}'
    )


def run_pool(queue: list[Mutant], start, finish, report, jobs: int) -> None:
    """Run ``queue`` with at most ``jobs`` children at a time.

    ``start(m)`` returns (pid, timeout s) or None when ``m`` needs no child;
    ``finish(m, exit code, seconds)`` records a child's end (exit code -9 after the timeout).
    """
    running: dict[int, tuple[Mutant, float, float]] = {}
    queue = list(queue)
    while queue or running:
        while queue and len(running) < jobs:
            m = queue.pop(0)
            started = start(m)
            if started is None:
                report(m)
                continue
            pid, timeout = started
            running[pid] = (m, time.monotonic(), timeout)
        pid, status = os.waitpid(-1, os.WNOHANG)
        if pid and pid in running:
            m, t0, _ = running.pop(pid)
            finish(m, os.waitstatus_to_exitcode(status), time.monotonic() - t0)
            report(m)
            continue
        now = time.monotonic()
        for pid, (m, t0, timeout) in list(running.items()):
            if now - t0 > timeout:
                _kill(pid)
                running.pop(pid)
                finish(m, -9, now - t0)
                report(m)
        time.sleep(0.01)


def main(argv: list[str] | None = None) -> int:
    """Parse the command line, run the mutants, print the table (exit 1 below --min-score)."""
    ap = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    ap.add_argument('--only', default='', help='only target paths containing this text')
    ap.add_argument('--list', action='store_true', help='list the mutants and exit')
    ap.add_argument(
        '--with-learning', action='store_true', help='also dmv_sched/learning (LEARNING)'
    )
    ap.add_argument('--semantic-only', action='store_true', help='only the hand-written mutants')
    ap.add_argument('--tests', nargs='*', default=None, help='test paths (default: the fast set)')
    ap.add_argument('--results', default='/tmp/dmv_mutate_results.json', help='JSON output')
    ap.add_argument('--resume', action='store_true', help='reuse outcomes in --results')
    ap.add_argument(
        '--reuse-coverage', action='store_true', help='reuse the call trace of an earlier run'
    )
    ap.add_argument(
        '--coverage-file', default='', help='the call trace (default: beside --results)'
    )
    ap.add_argument('--coverage-only', action='store_true', help='take the call trace and exit')
    ap.add_argument('--key', default='', help='run only mutants whose key contains this text')
    ap.add_argument(
        '--keys-file', default='', help='run only the mutants whose keys it lists (JSON)'
    )
    ap.add_argument('--jobs', type=int, default=1, help='mutants run at the same time')
    ap.add_argument(
        '--sample', type=int, default=0, help='run the semantic mutants and N generated ones'
    )
    ap.add_argument('--seed', type=int, default=1, help='seed of --sample and --verify')
    ap.add_argument(
        '--static',
        action='store_true',
        help='no call-trace run: every mutant runs its mirror test file, then the references, '
        'then the other test files, to the first failure (a loaded machine)',
    )
    ap.add_argument(
        '--fresh',
        action='store_true',
        help='every mutant in a fresh import of the product and the tests (slow; the default '
        'patches the collected session in a forked child and runs only module-level mutants '
        'fresh)',
    )
    ap.add_argument(
        '--verify',
        type=int,
        default=30,
        help='in-process run: also run every survivor and N killed mutants fresh (agreement)',
    )
    ap.add_argument('--timeout', type=float, default=1800.0, help='seconds per mutant (--static)')
    ap.add_argument('--min-score', type=float, default=90.0, help='percent; exit 1 below it')
    args = ap.parse_args(argv)

    targets = [
        p for p in default_targets(args.with_learning) if args.only in str(p.relative_to(REPO))
    ]
    mutants, spans, stale = build_mutants(targets)
    if args.key:
        mutants = [m for m in mutants if args.key in m.key]
    if args.semantic_only:
        mutants = [m for m in mutants if ':semantic:' in m.key]
    if args.keys_file:
        wanted = set(json.loads(Path(args.keys_file).read_text()))
        mutants = [m for m in mutants if m.key in wanted]
    if args.sample:
        # every semantic mutant and a seeded uniform sample of the generated ones: the
        # score of the sample estimates the full run's (binomial standard error shown)
        gen = [m for m in mutants if ':semantic:' not in m.key]
        keep = set(random.Random(args.seed).sample(range(len(gen)), min(args.sample, len(gen))))
        picked = {id(m) for k, m in enumerate(gen) if k in keep}
        mutants = [m for m in mutants if ':semantic:' in m.key or id(m) in picked]
    for s in stale:
        print(f'STALE semantic mutant: {s}', file=sys.stderr)
    if args.list:
        for m in mutants:
            print(f'{m.path}:{m.line}  {m.key}')
        print(f'{len(mutants)} mutants', file=sys.stderr)
        return 0

    tests = args.tests or [t for t in DEFAULT_TESTS if (REPO / t).exists()]
    os.chdir(REPO)
    sys.path.insert(0, str(REPO))  # the working tree's dmv_sched, as `python -m pytest` sees it
    preload()
    cov_file = Path(args.coverage_file or Path(args.results).with_suffix('.coverage.json'))
    if args.static:
        cov = {'hits': {}, 'durations': {}, 'seconds': 0.0}
    elif args.reuse_coverage and cov_file.exists():
        cov = json.loads(cov_file.read_text())
        cov.setdefault('seconds', 0.0)
    else:
        print(f'coverage run of {" ".join(tests)} ...', flush=True)
        # every target's lines, whatever --only says: one trace serves later --only runs
        cov = coverage_map(default_targets(with_learning=True), tests, cov_file)
    if args.coverage_only:
        print(f'  {len(cov["durations"])} tests, {cov["seconds"]:.0f} s -> {cov_file}')
        return 0
    base = sum(cov['durations'].values())
    print(f'  {len(cov["durations"])} tests, {cov["seconds"]:.0f} s', flush=True)

    index = _index(cov)
    done = {}
    res_path = Path(args.results)
    if args.resume and res_path.exists():
        done = {r['key']: r for r in json.loads(res_path.read_text())['mutants']}
    equivalent = load_equivalent()
    began = time.monotonic()
    pending = [m for m in mutants if m.key not in done]
    # the hand-written semantic mutants first, then the math before the bookkeeping, so
    # an interrupted run (--resume continues it) has covered what matters most
    order = {name: k for k, name in enumerate(PRIORITY)}
    pending.sort(key=lambda m: (':semantic:' not in m.key, order.get(Path(m.path).stem, 99)))
    for m in mutants:
        if m.key in done:
            m.outcome = done[m.key]['outcome']
            m.extra = {k: v for k, v in done[m.key].items() if k not in _ROW_KEYS}
    finished = 0
    total = len(pending)

    def report(m: Mutant) -> None:
        nonlocal finished
        finished += 1
        if m.outcome not in ('killed', ''):
            tag = 'equivalent' if m.key in equivalent else m.outcome.upper()
            print(f'[{finished}/{total}] {tag}: {m.path}:{m.line} {m.key}', flush=True)
        if finished % 50 == 0:
            spent = time.monotonic() - began
            print(f'  ... {finished}/{total} in {spent:.0f} s', flush=True)
        _save(res_path, mutants)

    def selected(m: Mutant) -> list[str] | None:
        sel = select_tests(m, index, spans[m.path])
        if sel:
            sel.sort(key=lambda t: (cov['durations'].get(t, 0.0), t))
        return sel

    def timeout_of(sel: list[str]) -> float:
        return 30.0 + 4.0 * sum(cov['durations'].get(t, 0.0) for t in sel)

    def start_fresh(m: Mutant):
        if args.static:
            return start_mutant(m, static_tests(m, tests)), args.timeout
        sel = selected(m)
        if not sel:
            m.outcome = 'uncovered'
            return None
        return start_mutant(m, sel), timeout_of(sel)

    def finish_fresh(m: Mutant, rc: int, secs: float) -> None:
        finish_mutant(m, rc, secs)
        if rc == -9 and args.static:  # a slow machine, not a hung mutant: no verdict
            m.outcome = 'timeout'

    if args.static or args.fresh:
        run_pool(pending, start_fresh, finish_fresh, report, args.jobs)
    else:
        run_inproc(pending, tests, cov, selected, timeout_of, report, args, cov_file, mutants)
    _save(res_path, mutants)
    print()
    print(table(mutants, equivalent))
    print(f'(fast-suite baseline {base:.0f} s; mutation run {time.monotonic() - began:.0f} s)')
    inproc = [m for m in mutants if 'inproc' in m.extra and 'fresh' in m.extra]
    if inproc:
        agree = sum(1 for m in inproc if m.extra['inproc'] == m.extra['fresh'])
        print(
            f'in-process vs fresh import, {len(inproc)} mutants run both ways: {agree} agree'
            + ''.join(
                f'\n  differs: {m.key} (in-process {m.extra["inproc"]}, fresh {m.extra["fresh"]})'
                for m in inproc
                if m.extra['inproc'] != m.extra['fresh']
            )
        )
    unused = sorted(set(equivalent) - {m.key for m in mutants})
    for u in unused:
        print(f'note: {EQUIVALENT_FILE.name} lists a mutant that no longer exists: {u}')
    denom = sum(
        1
        for m in mutants
        if m.outcome == 'killed' or (m.key not in equivalent and m.outcome != 'timeout')
    )
    killed = sum(1 for m in mutants if m.outcome == 'killed')
    score = 100.0 * killed / denom if denom else 100.0
    return 0 if score >= args.min_score and not stale else 1


def run_inproc(pending, tests, cov, selected, timeout_of, report, args, cov_file, mutants):
    """Collect the fast suite once; each mutant patched into a forked child of it.

    Module-level mutants (constants, class bodies), functions the collection itself ran,
    and mutants the patch cannot apply go to a fresh-import run (a subprocess of this
    script with ``--fresh``), as do every survivor and ``--verify`` killed ones (their
    two outcomes are kept; the fresh one counts).
    """
    import pytest

    fresh: list[Mutant] = []
    inproc: list[tuple[Mutant, list[str]]] = []
    for m in pending:
        sel = selected(m)
        if not sel:
            m.outcome = 'uncovered'
            report(m)
        elif m.func == '<module>' or _called_at_collection(m, cov):
            fresh.append(m)
        else:
            inproc.append((m, sel))
    sels = {m.key: sel for m, sel in inproc}
    print(
        f'{len(inproc)} mutants in process, {len(fresh)} at module level or run while '
        'collecting (fresh imports)',
        flush=True,
    )

    def body(items: dict) -> None:
        def start(m: Mutant):
            chosen = [items[t] for t in sels[m.key] if t in items]
            if not chosen:
                m.outcome = 'uncovered'
                return None
            return start_inproc(m, chosen), timeout_of(sels[m.key])

        def finish(m: Mutant, rc: int, secs: float) -> None:
            if rc == NO_PATCH:
                fresh.append(m)
                m.outcome = ''
                return
            finish_mutant(m, rc, secs)
            m.extra['inproc'] = m.outcome

        run_pool([m for m, _ in inproc], start, finish, report, args.jobs)

    class Plugin:
        @pytest.hookimpl(tryfirst=True)
        def pytest_runtestloop(self, session):
            body({item.nodeid: item for item in session.items})
            return True

    if inproc:
        pytest.main(_pytest_args(tests, ['-s', '-p', 'no:randomly']), plugins=[Plugin()])
    survivors = [m for m, _ in inproc if m.outcome in ('survived', 'uncovered')]
    killed = [m for m, _ in inproc if m.outcome == 'killed']
    rng = random.Random(args.seed)
    check = survivors + rng.sample(killed, min(args.verify, len(killed)))
    keys = [m.key for m in fresh] + [m.key for m in check if m not in fresh]
    if not keys:
        return
    print(f'fresh-import run of {len(keys)} mutants ...', flush=True)
    keys_file = Path(args.results).with_suffix('.fresh-keys.json')
    keys_file.write_text(json.dumps(keys))
    sub_results = Path(args.results).with_suffix('.fresh.json')
    cmd = [sys.executable, str(Path(__file__).resolve()), '--fresh', '--reuse-coverage',
           '--coverage-file', str(cov_file), '--keys-file', str(keys_file),
           '--results', str(sub_results), '--jobs', str(args.jobs), '--min-score', '0',
           *(['--with-learning'] if args.with_learning else []), '--tests', *tests]  # fmt: skip
    import subprocess

    subprocess.run(cmd, check=False)
    rows = {r['key']: r for r in json.loads(sub_results.read_text())['mutants']}
    for m in mutants:
        r = rows.get(m.key)
        if r is None:
            continue
        m.extra['fresh'] = r['outcome']
        m.outcome = r['outcome']
        m.seconds = r['seconds']
        if 'inproc' not in m.extra:
            m.extra['mode'] = 'fresh'


_ROW_KEYS = ('key', 'path', 'line', 'outcome', 'seconds', 'tests')


def _save(path: Path, mutants: list[Mutant]) -> None:
    rows = [
        {'key': m.key, 'path': m.path, 'line': m.line, 'outcome': m.outcome,
         'seconds': round(m.seconds, 2), 'tests': m.tests_run, **m.extra}
        for m in mutants if m.outcome
    ]  # fmt: skip
    path.write_text(json.dumps({'mutants': rows}, indent=0))


if __name__ == '__main__':
    sys.exit(main())
