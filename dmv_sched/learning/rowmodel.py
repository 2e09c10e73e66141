"""Version-2 surrogates at run time: raw belief rows in, predicted trace and guard out.

This module owns the on-robot side of a *row graph* (:mod:`dmv_sched.learning.rowgraph`):
loading and checking it (:class:`RowSurrogate`), the allocation-free hot path of a robot's
rankings (:class:`RowRanker`), and the ``dnn`` scheduler built on it with its
out-of-distribution guard (:class:`GuardedLearned`). It must not train, and it needs only
numpy and onnxruntime.

The guard: the model card stores the training split's feature ranges
(``feature_ranges``); the graph reports, per candidate, how far its features lie outside
them (``excess``: 0 inside, NaN for an undefined feature). A ranking with a candidate
outside (or a non-finite input) leaves the fast path; the graph's per-row excess says which
candidates are outside (a graph of the earlier layout sums the excess over the rows: then
the numpy reference features say it, :meth:`RowSurrogate.outside`; an undefined feature is
diagnosed by them in both layouts), and

- ``position_cov`` models: each candidate outside is ranked by the exact local merit
  (:class:`~dmv_sched.core.scheduling.LocalExact`'s trace(P_i+), the same units as the
  predictions), the others by the model;
- ``trace`` models: the whole ranking is the ``metadata`` heuristic's (smallest trace(P_j-)
  first), as predictions and trace(P_j-) are not on one scale.

Every ranking and candidate is counted on the scheduler (:attr:`GuardedLearned.counters`),
which the offline engine reports and the agent node's diagnostics read.
"""

from __future__ import annotations

import hashlib
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from dmv_sched.core.belief import Belief
from dmv_sched.core.scheduling import Candidate, Scheduler, _merit_true
from dmv_sched.learning.errors import LearningError
from dmv_sched.learning.features import FeatureSpec, get_feature_spec, row_algebra
from dmv_sched.learning.rowfeatures import (
    META_COLUMNS,
    ROW_COLUMNS,
    outside_box,
    row_features,
    rows_from,
)

#: card_version of row-graph models
ROW_CARD_VERSION = 2
ROWS_INPUT = 'rows'
ROW_OUTPUTS = ('trace', 'excess')


def is_row_card(card: Mapping) -> bool:
    """True if ``card`` describes a row-graph (version 2) model."""
    return int(card.get('card_version', 1)) >= ROW_CARD_VERSION


class RowSurrogate:
    """A loaded row-graph surrogate, checked against its card.

    Attributes:
        path: the .onnx file; card: its model card.
        feature_spec: the feature set (its row algebra is the graph's front).
        metadata: the metadata variant the rows carry ('trace' or 'position_cov').
        ranges: (lo, hi) float64 (F,) arrays of the card's ``feature_ranges``.
        width: row columns K.
        per_row: True if the graph's ``excess`` is per row (N, 1), False for the earlier
            layout's sum over rows (1, 1).
    """

    def __init__(self, path: Path, card: Mapping, session, spec: FeatureSpec) -> None:
        """Use :meth:`load`."""
        self.path = path
        self.card = dict(card)
        self.feature_spec = spec
        self.metadata = spec.metadata
        self.algebra = row_algebra(spec)
        r = card['feature_ranges']
        self.ranges = (
            np.asarray(r['min'], dtype=np.float64),
            np.asarray(r['max'], dtype=np.float64),
        )
        self.width = self.algebra.width
        self._session = session
        self.per_row = list(session.get_outputs()[1].shape) == ['N', 1]

    @classmethod
    def load(cls, path: str | Path, card: Mapping | None = None) -> RowSurrogate:
        """Load ``path`` with its card (read from beside it when None).

        Raises:
            LearningError: missing file, sha256 mismatch, a card without a row feature set
                or ranges, or a graph whose input/outputs differ from the card's.
        """
        from dmv_sched.learning.surrogate import _session_options, card_path_for, read_card

        path = Path(path)
        card_file = card_path_for(path)
        card = read_card(card_file) if card is None else card
        where = f'model card {str(card_file)!r}'
        try:
            blob = path.read_bytes()
        except OSError as err:
            raise LearningError(f'cannot read surrogate model {str(path)!r}: {err}') from err
        sha = hashlib.sha256(blob).hexdigest()
        if card.get('sha256') != sha:
            raise LearningError(
                f'surrogate model {str(path)!r} has sha256 {sha} but {where} records '
                f'{card.get("sha256")!r}: the file is corrupt or belongs to another card; '
                'reinstall it or retrain with `dmv-sched train`'
            )
        spec = FeatureSpec.from_dict(card.get('features', {}), where)
        if row_algebra(spec) is None:
            raise LearningError(f'{where}: feature set {spec.name!r} has no row algebra')
        ranges = card.get('feature_ranges') or {}
        if len(ranges.get('min', ())) != spec.n_features:
            raise LearningError(f'{where}: feature_ranges must give {spec.n_features} min/max')
        import onnxruntime as ort

        try:
            session = ort.InferenceSession(
                blob, sess_options=_session_options(), providers=['CPUExecutionProvider']
            )
        except Exception as err:  # onnxruntime raises its own pybind exception types
            raise LearningError(
                f'onnxruntime cannot load surrogate model {str(path)!r}: {err}; reinstall it '
                'or retrain with `dmv-sched train`'
            ) from err
        width = len(ROW_COLUMNS) + len(META_COLUMNS[spec.metadata])
        ins = [(i.name, i.type, list(i.shape)) for i in session.get_inputs()]
        outs = [o.name for o in session.get_outputs()]
        ex_shape = list(session.get_outputs()[-1].shape)
        if (
            ins != [(ROWS_INPUT, 'tensor(double)', ['N', width])]
            or outs != list(ROW_OUTPUTS)
            or ex_shape not in (['N', 1], [1, 1])
        ):
            raise LearningError(
                f'surrogate {str(path)!r} has inputs {ins} and outputs {outs}; a row graph of '
                f'{spec.name!r} takes {ROWS_INPUT!r} double [N, {width}] and gives '
                f'{list(ROW_OUTPUTS)}; retrain it with `dmv-sched train`'
            )
        return cls(path, card, session, spec)

    def run(self, rows: np.ndarray) -> tuple[np.ndarray, float]:
        """(trace (m,), excess summed over the rows) of float64 rows (m, K)."""
        trace, excess = self.run_rows(rows)
        return trace, float(excess.sum())

    def run_rows(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(trace (m,), excess (m,) per row, or (1,) summed in the earlier layout)."""
        rows = np.ascontiguousarray(rows, dtype=np.float64)
        trace, excess = self._session.run(list(ROW_OUTPUTS), {ROWS_INPUT: rows})
        return trace[:, 0], excess[:, 0]

    def features(self, rows: np.ndarray) -> np.ndarray:
        """The numpy reference features of ``rows`` (spec order), float64 (m, F)."""
        return row_features(self.algebra, rows)

    def outside(self, rows: np.ndarray) -> np.ndarray:
        """(m,) mask of rows with a feature outside the card's ranges (NaN counts as outside)."""
        return outside_box(self.features(rows), *self.ranges)

    def predict_trace(self, x_i, P_i, R, meta_j, z) -> np.ndarray:
        """Predicted trace(P_i+) of m candidates (the arrays of ``rows_from``), in chunks."""
        rows = rows_from(x_i, P_i, R, meta_j, z)
        return np.concatenate(
            [self.run(rows[a : a + 65536])[0] for a in range(0, len(rows), 65536)] or [[]]
        )

    def diagnose(self, rows: np.ndarray, features: np.ndarray | None = None) -> None:
        """Raise LearningError naming the first row and input that makes a feature undefined.

        ``features``: :meth:`features` of ``rows`` when the caller has them already.
        """
        F = self.features(rows) if features is None else features
        bad = ~np.isfinite(rows).all(axis=1) | ~np.isfinite(F).all(axis=1)
        if not bad.any():
            return
        k = int(np.flatnonzero(bad)[0])
        cols = (*ROW_COLUMNS, *META_COLUMNS[self.metadata])
        nonfinite = [c for c, v in zip(cols, rows[k], strict=True) if not np.isfinite(v)]
        if nonfinite:
            what = f'{nonfinite[0]} = {rows[k][cols.index(nonfinite[0])]!r}'
        else:
            f = int(np.flatnonzero(~np.isfinite(F[k]))[0])
            what = (
                f'feature {self.feature_spec.names[f]!r} is undefined (a non-positive variance, '
                'range or trace, or a covariance that is not positive definite)'
            )
        raise LearningError(
            f'candidate row {k}: {what}; the surrogate needs finite, positive-definite inputs: '
            f'row {rows[k].tolist()}'
        )


class RowRanker:
    """The robot's hot path: rows written into a preallocated buffer, one bound session call.

    Per call it writes robot i's belief and each candidate's (z, R, metadata) into a float64
    buffer an onnxruntime IOBinding reads in place (one binding per row count m), and the
    graph writes the predicted traces and the guard's excess into preallocated outputs: no
    feature code, no per-call allocation, no input dict. Not thread-safe (one
    per robot / scheduler); more than ``max_rows`` candidates go through the general path.
    """

    def __init__(self, surrogate: RowSurrogate, max_rows: int = 64) -> None:
        """Allocate the buffers of up to ``max_rows`` candidates."""
        self.surrogate = surrogate
        self.max_rows = int(max_rows)
        K = surrogate.width
        self._K = K
        self._x = np.zeros((self.max_rows, K))
        self._flat = self._x.reshape(-1)
        self._y = np.zeros((self.max_rows, 1))
        self._excess = np.zeros((self.max_rows if surrogate.per_row else 1, 1))
        self._runs: dict[int, tuple] = {}
        self._pc = surrogate.metadata == 'position_cov'
        import onnxruntime as ort

        self._ort = ort
        self._opts = ort.RunOptions()
        self._run = surrogate._session._sess.run_with_iobinding

    def _binding(self, m: int):
        ort = self._ort
        b = self.surrogate._session.io_binding()
        b.bind_ortvalue_input(ROWS_INPUT, ort.OrtValue.ortvalue_from_numpy(self._x[:m]))
        ex = self._excess[:m] if self.surrogate.per_row else self._excess
        for name, arr in zip(ROW_OUTPUTS, (self._y[:m], ex), strict=True):
            b.bind_ortvalue_output(name, ort.OrtValue.ortvalue_from_numpy(arr))
        entry = (b, b._iobinding)
        self._runs[m] = entry
        return entry

    def rows(self, own: Belief, candidates: Sequence[Candidate]) -> list[float]:
        """The flattened rows of ``candidates`` (the buffer's layout)."""
        head = own.x.tolist() + own.P.ravel().tolist()
        out: list[float] = []
        pc = self._pc
        for c in candidates:
            # tolist() once per array: indexing numpy scalars costs ~0.1 us each
            z = c.z.tolist()
            (r00, r01), (r10, r11) = c.R.tolist()
            out += head
            out += (z[0], z[1], r00, 0.5 * (r01 + r10), r11)
            if pc:
                out += (c.position_cov[0], c.position_cov[1], c.position_cov[2])
            else:
                out.append(c.trace)
        return out

    def __call__(
        self, own: Belief, candidates: Sequence[Candidate]
    ) -> tuple[np.ndarray, np.ndarray]:
        """(predicted traces (m,), excess (m,) per row or (1,) summed), views.

        The views are valid until the next call. An excess other than 0 (a candidate
        outside the training ranges, or NaN: an undefined feature) is for the caller.
        """
        m = len(candidates)
        if m > self.max_rows:
            rows = np.array(self.rows(own, candidates), dtype=np.float64).reshape(m, self._K)
            return self.surrogate.run_rows(rows)
        self._flat[: m * self._K] = self.rows(own, candidates)
        entry = self._runs.get(m) or self._binding(m)
        self._run(entry[1], self._opts)
        ex = self._excess[:m, 0] if self.surrogate.per_row else self._excess[:, 0]
        return self._y[:m, 0], ex

    def last_rows(self, m: int) -> np.ndarray:
        """A copy of the rows of the last call with m candidates."""
        return self._x[:m].copy()


class GuardedLearned(Scheduler):
    """``dnn`` on a row-graph surrogate, with the out-of-distribution guard.

    Attributes:
        ranker: its :class:`RowRanker`.
        metadata: 'trace' or 'position_cov', the variant the model reads.
        rankings, candidates: rankings made and candidates ranked.
        ood_rankings, ood_candidates: of those, outside the card's feature ranges (ranked
            by the fallback, see the module docstring).
    """

    name = 'dnn'

    def __init__(self, surrogate: RowSurrogate, max_rows: int = 64) -> None:
        """Build the ranker of ``surrogate``."""
        self.ranker = RowRanker(surrogate, max_rows)
        self.surrogate = surrogate
        self.metadata = surrogate.metadata
        self.rankings = 0
        self.candidates = 0
        self.ood_rankings = 0
        self.ood_candidates = 0

    @property
    def counters(self) -> dict[str, int]:
        """The guard's counters (engine report, agent diagnostics)."""
        return {
            'dnn_rankings': self.rankings,
            'dnn_candidates': self.candidates,
            'dnn_ood_rankings': self.ood_rankings,
            'dnn_ood_candidates': self.ood_candidates,
        }

    def rank(self, own, candidates, beliefs, remaining_budget):
        """Smallest predicted trace(P_i+) first; the fallback for candidates outside."""
        trace, excess = self.ranker(own, candidates)
        self.rankings += 1
        self.candidates += len(candidates)
        if not any(excess.tolist()):  # every candidate inside the ranges (NaN is truthy)
            merit = trace.copy()
            return merit.argsort(kind='stable').tolist(), merit
        return self._guarded(own, candidates, trace.copy(), excess)

    def _guarded(self, own, candidates, trace, excess):
        s = self.surrogate
        if s.per_row and np.isfinite(excess).all():
            outside = excess > 0.0  # the graph's own per-row guard: no numpy features
        else:
            rows = np.array(self.ranker.rows(own, candidates), dtype=np.float64).reshape(
                len(candidates), s.width
            )
            F = s.features(rows)  # once: the diagnosis and the guard's mask read the same
            s.diagnose(rows, F)  # raises on undefined features, naming the input
            outside = outside_box(F, *s.ranges)
        n_out = int(outside.sum())
        self.ood_rankings += 1
        self.ood_candidates += n_out
        if self.metadata == 'position_cov':
            idx = np.flatnonzero(outside)
            exact = _local_exact_merit(own, [candidates[k] for k in idx])
            trace[idx] = exact
            return trace.argsort(kind='stable').tolist(), trace
        meta = np.array([c.trace for c in candidates], dtype=np.float64)
        return meta.argsort(kind='stable').tolist(), trace


def _local_exact_merit(own: Belief, cands: Sequence[Candidate]) -> np.ndarray:
    """LocalExact's trace(P_i+) (position_cov metadata, j's position seen through z)."""
    Z = np.array([c.z for c in cands], dtype=np.float64)
    ang = own.x[2] + Z[:, 1]
    X = np.stack([own.x[0] + Z[:, 0] * np.cos(ang), own.x[1] + Z[:, 0] * np.sin(ang)], axis=1)
    pc = np.array([c.position_cov for c in cands], dtype=np.float64)
    return _merit_true(own, cands, X, pc[:, (0, 1, 1, 2)].reshape(-1, 2, 2))


def load_row_scheduler(path: str | Path, metadata: str | None = None) -> GuardedLearned:
    """The guarded ``dnn`` scheduler of the row-graph model at ``path``.

    Raises:
        LearningError: a bad model or card; or the model reads a metadata variant other
            than ``metadata`` (when given).
    """
    s = RowSurrogate.load(path)
    if metadata is not None and s.metadata != metadata:
        raise LearningError(
            f'surrogate {str(path)!r} reads {s.metadata!r} metadata, but the teammates '
            f'broadcast {metadata!r}; use a model trained for {metadata!r}'
        )
    return GuardedLearned(s)


__all__ = [
    'GuardedLearned',
    'ROW_CARD_VERSION',
    'RowRanker',
    'RowSurrogate',
    'get_feature_spec',
    'is_row_card',
    'load_row_scheduler',
]
