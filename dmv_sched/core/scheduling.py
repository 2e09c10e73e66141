"""Measurement schedulers: which q of the m measured teammates robot i processes.

Symbols (seed paper, Sec. II-III): robot i holds its propagated belief
(x_i, P_i); it measured m teammates (the *candidates*, V_z^i), each with its
own measurement z_j (range, bearing) of noise covariance R_j, and it knows
teammate metadata (trace(P_j-) in the paper; optionally the 2x2 position
covariance). It may process at most q measurements (the budget).

Every scheduler ranks the candidates that remain, best first, from what it is
allowed to know. The greedy loop of Algorithm 1 (driven by
:class:`dmv_sched.core.agent.MeasurementStep`) asks for a new ranking after each
applied update, with i's updated belief. The objective is Eq. (8): maximize the
trace *reduction*, i.e. pick the smallest (predicted) trace(P_i+). Algorithm 1,
line 8 of the paper says argmax; that contradicts Eq. (8), and we implement the
objective.

Schedulers and what they need before choosing:

=============  =====================================  ======================================
name           merit used to rank                      information before choosing
=============  =====================================  ======================================
``dnn``        surrogate-predicted trace(P_i+)         metadata only (one scalar per teammate)
``sg``         true trace(P_i+) of the DMV update      full beliefs of all m candidates
``local_exact``true trace(P_i+), from position_cov     position_cov metadata (3 numbers each)
               metadata and j's position seen via z_j
``metadata``   trace(P_j-) (smallest first)            metadata only
``random``     a seeded random order                   nothing
``optimal``    exhaustive: best ordered q-subset       full beliefs of all m candidates
               under sequential DMV
``all``        all candidates, budget ignored           full beliefs of all m candidates
``none``       no update (dead reckoning)              nothing
=============  =====================================  ======================================
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dmv_sched.core.belief import Belief
from dmv_sched.core.dmv import dmv_merit_batch, dmv_update
from dmv_sched.core.errors import CoreError

#: Names every part of the product accepts (the engine, the CLI, the agent node).
SCHEDULER_NAMES = ('dnn', 'sg', 'local_exact', 'metadata', 'random', 'optimal', 'all', 'none')


@dataclass(frozen=True, eq=False)
class Candidate:
    """One teammate robot i measured at this step.

    Attributes:
        target_id: the teammate's robot id.
        z: i's measurement of it, [range m, bearing rad], shape (2,).
        R: the measurement's noise covariance, shape (2, 2) [m^2, rad^2].
        trace: the teammate's metadata trace(P_j-) [m^2 + rad^2], or None if unknown.
        position_cov: metadata [Pxx, Pxy, Pyy] of its position covariance [m^2], or None.
    """

    target_id: int
    z: NDArray[np.float64]
    R: NDArray[np.float64]
    trace: float | None = None
    position_cov: NDArray[np.float64] | None = None

    def position_cov_matrix(self) -> NDArray[np.float64]:
        """The 2x2 position covariance from ``position_cov`` (CoreError if absent)."""
        if self.position_cov is None:
            raise CoreError(f'candidate {self.target_id}: no position_cov metadata')
        a, b, c = (float(v) for v in self.position_cov)
        return np.array([[a, b], [b, c]])


#: Predictor of trace(P_i+) for a batch of candidates from local information and
#: metadata: (own belief, candidates) -> predicted traces, shape (m,).
TracePredictor = Callable[[Belief, Sequence[Candidate]], NDArray[np.float64]]


class Scheduler:
    """Base class: ranks remaining candidates, best first.

    Attributes:
        name: one of :data:`SCHEDULER_NAMES`.
        needs_beliefs: True if the full beliefs of all candidates are requested
            before choosing (SG, optimal, all): m belief transfers per step.
        metadata: the metadata variant the scheduler reads ('trace',
            'position_cov') or None.
    """

    name = ''
    needs_beliefs = False
    metadata: str | None = None

    def budget(self, q: int, m: int) -> int:
        """How many of the m candidates to process with budget q."""
        return min(q, m)

    def rank(
        self,
        own: Belief,
        candidates: Sequence[Candidate],
        beliefs: Mapping[int, Belief],
        remaining_budget: int,
    ) -> tuple[list[int], NDArray[np.float64] | None]:
        """Order ``candidates`` best first; also the merit per candidate if there is one.

        Args:
            own: robot i's current belief (updated by the measurements applied so far).
            candidates: the candidates not yet processed.
            beliefs: teammates' beliefs received so far (all candidates' for
                schedulers with ``needs_beliefs``).
            remaining_budget: updates still allowed at this step.

        Returns:
            (indices into ``candidates`` best first, merits aligned with
            ``candidates`` or None).
        """
        raise NotImplementedError


def _merit_true(own: Belief, candidates: Sequence[Candidate], X_j, P_j) -> NDArray[np.float64]:
    """trace(P_i+) of each candidate's DMV update (the core's batched merit).

    ``check=False``: every input is validated where it enters the product, so the
    per-call validation would only repeat it. Beliefs are :class:`Belief` objects
    (validated at construction; the agent node converts GetBelief answers with
    ``Belief(...)``), metadata and measurement R are checked SPD by the agent node's
    converters and come from validated noise models in the engine. The zero-range
    check of the Jacobians always runs. No gate here, so z is not needed (trace(P+)
    does not depend on it).
    """
    R = np.array([c.R for c in candidates])
    traces, _ = dmv_merit_batch(own.x, own.P, X_j, P_j, None, R, check=False)
    return traces


class SequentialGreedy(Scheduler):
    """SG: rank by the true trace(P_i+) of each candidate's DMV update (full beliefs)."""

    name = 'sg'
    needs_beliefs = True

    def rank(self, own, candidates, beliefs, remaining_budget):
        """Smallest true trace(P_i+) first."""
        X = np.array([beliefs[c.target_id].x for c in candidates])
        P = np.array([beliefs[c.target_id].P for c in candidates])
        merit = _merit_true(own, candidates, X, P)
        return merit.argsort(kind='stable').tolist(), merit


def position_seen(own: Belief, z: NDArray[np.float64]) -> NDArray[np.float64]:
    """Teammate position implied by i's estimate and its measurement z = (r, b) [m]."""
    ang = own.x[2] + z[1]
    return np.array([own.x[0] + z[0] * math.cos(ang), own.x[1] + z[0] * math.sin(ang)])


class LocalExact(Scheduler):
    """Exact DMV merit from position_cov metadata, with j's position seen through z_j.

    For range-bearing measurements H_j has a zero heading column, so trace(P_i+)
    depends on teammate j only through its position and its 2x2 position covariance.
    The covariance comes from the metadata; the linearization point of j is where i's
    own estimate and measurement put it, so no belief is transferred before choosing.
    """

    name = 'local_exact'
    metadata = 'position_cov'

    def rank(self, own, candidates, beliefs, remaining_budget):
        """Smallest locally computed trace(P_i+) first."""
        missing = [c.target_id for c in candidates if c.position_cov is None]
        if missing:
            raise CoreError(f'candidate {missing[0]}: no position_cov metadata')
        # j's position seen through z (position_seen, vectorized) and its 2x2 block
        Z = np.array([c.z for c in candidates], dtype=np.float64)
        ang = own.x[2] + Z[:, 1]
        X = np.empty((len(candidates), 2))
        X[:, 0] = own.x[0] + Z[:, 0] * np.cos(ang)
        X[:, 1] = own.x[1] + Z[:, 0] * np.sin(ang)
        pc = np.array([c.position_cov for c in candidates], dtype=np.float64)
        P = pc[:, (0, 1, 1, 2)].reshape(-1, 2, 2)
        merit = _merit_true(own, candidates, X, P)
        return merit.argsort(kind='stable').tolist(), merit


class Learned(Scheduler):
    """DNN (Algorithm 1): rank by the surrogate's predicted trace(P_i+), metadata only."""

    name = 'dnn'

    def __init__(self, predictor: TracePredictor, metadata: str = 'trace') -> None:
        """Wrap ``predictor`` (e.g. an ONNX surrogate); ``metadata`` is the variant it reads."""
        self.predictor = predictor
        self.metadata = metadata

    def rank(self, own, candidates, beliefs, remaining_budget):
        """Smallest predicted trace(P_i+) first (Eq. 8; not Alg. 1 line 8's argmax)."""
        merit = np.asarray(self.predictor(own, candidates), dtype=np.float64)
        if merit.shape != (len(candidates),) or not np.isfinite(merit).all():
            raise CoreError(
                f'trace predictor returned {merit!r} for {len(candidates)} candidates; '
                'expected that many finite values'
            )
        return merit.argsort(kind='stable').tolist(), merit


class MetadataHeuristic(Scheduler):
    """Prioritize by metadata: the teammates with the smallest trace(P_j-) first."""

    name = 'metadata'
    metadata = 'trace'

    def rank(self, own, candidates, beliefs, remaining_budget):
        """Smallest trace(P_j-) first."""
        merit = np.array([c.trace for c in candidates], dtype=np.float64)
        return list(np.argsort(merit, kind='stable')), merit


class RandomChoice(Scheduler):
    """A seeded random order (the paper's baseline)."""

    name = 'random'

    def __init__(self, seed: int = 0) -> None:
        """Use ``np.random.default_rng(seed)``."""
        self.rng = np.random.default_rng(seed)

    def rank(self, own, candidates, beliefs, remaining_budget):
        """A random permutation."""
        return [int(k) for k in self.rng.permutation(len(candidates))], None


def sequential_trace(own: Belief, seq: Sequence[Candidate], beliefs: Mapping[int, Belief]) -> float:
    """trace(P_i+) after the DMV updates of ``seq`` in order (Eq. 7), no gating."""
    x, P = own.x, own.P
    for c in seq:
        b = beliefs[c.target_id]
        res = dmv_update(x, P, b.x, b.P, c.z, c.R)
        x, P = res.x, res.P
    return float(np.trace(P))


def optimal_sequence(
    own: Belief, candidates: Sequence[Candidate], beliefs: Mapping[int, Belief], q: int
) -> tuple[tuple[int, ...], float]:
    """Exhaustive optimum: the ordered q-subset minimizing trace(P_i+) (indices, trace).

    Sequential DMV is not order-invariant, so every ordering of every subset is tried:
    m! / (m - q)! sequences. Meant for small m (the paper's m = 4, q = 2: 12).
    """
    q = min(q, len(candidates))
    if q == 0:
        return (), float(np.trace(own.P))
    best: tuple[tuple[int, ...], float] | None = None
    for perm in itertools.permutations(range(len(candidates)), q):
        tr = sequential_trace(own, [candidates[k] for k in perm], beliefs)
        if best is None or tr < best[1] - 1e-15:
            best = (perm, tr)
    assert best is not None
    return best


class Optimal(Scheduler):
    """Exhaustive reference optimum over ordered q-subsets (full beliefs)."""

    name = 'optimal'
    needs_beliefs = True

    def rank(self, own, candidates, beliefs, remaining_budget):
        """The optimal sequence's members first, in its order; the rest after."""
        seq, _ = optimal_sequence(own, candidates, beliefs, remaining_budget)
        rest = [k for k in range(len(candidates)) if k not in seq]
        return list(seq) + rest, None


class AllMeasurements(Scheduler):
    """Process every candidate (no budget), in teammate-id order."""

    name = 'all'
    needs_beliefs = True

    def budget(self, q, m):
        """All m."""
        return m

    def rank(self, own, candidates, beliefs, remaining_budget):
        """Teammate-id order."""
        return sorted(range(len(candidates)), key=lambda k: candidates[k].target_id), None


class NoMeasurements(Scheduler):
    """Dead reckoning: never process a teammate measurement."""

    name = 'none'

    def budget(self, q, m):
        """Zero."""
        return 0

    def rank(self, own, candidates, beliefs, remaining_budget):
        """Nothing is ever chosen."""
        return [], None


def make_scheduler(
    name: str,
    *,
    predictor: TracePredictor | None = None,
    seed: int = 0,
    metadata: str = 'trace',
) -> Scheduler:
    """Build a scheduler by name (``predictor`` is required for 'dnn')."""
    if name == 'dnn':
        if predictor is None:
            raise CoreError("scheduler 'dnn' needs a trace predictor (the ONNX surrogate)")
        return Learned(predictor, metadata=metadata)
    simple = {
        'sg': SequentialGreedy,
        'local_exact': LocalExact,
        'metadata': MetadataHeuristic,
        'optimal': Optimal,
        'all': AllMeasurements,
        'none': NoMeasurements,
    }
    if name == 'random':
        return RandomChoice(seed)
    if name in simple:
        return simple[name]()
    raise CoreError(f'unknown scheduler {name!r}; choose one of {", ".join(SCHEDULER_NAMES)}')
