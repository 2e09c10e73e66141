"""Build a scheduler by name, attaching the ONNX surrogate for ``dnn``.

The one factory the offline engine and the ROS agent node share, so both run
the same scheduler objects (:mod:`dmv_sched.core.scheduling`).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from dmv_sched.core.belief import Belief
from dmv_sched.core.scheduling import Candidate, Scheduler, TracePredictor, make_scheduler


def surrogate_predictor(model_path: str | Path | None = None) -> tuple[TracePredictor, object]:
    """A :data:`TracePredictor` on the ONNX surrogate (default: the shipped model).

    Returns (predictor, surrogate); raises LearningError on a bad model file.
    """
    from dmv_sched.learning.surrogate import Surrogate

    surrogate = Surrogate.load(model_path or None)

    def predict(own: Belief, candidates: Sequence[Candidate]) -> np.ndarray:
        R = np.array([c.R for c in candidates])
        trace_j = np.array([c.trace for c in candidates], dtype=np.float64)
        z = np.array([c.z for c in candidates])
        return surrogate.predict_trace(own.x, own.P, R, trace_j, z)

    return predict, surrogate


def build_scheduler(
    name: str, *, seed: int = 0, model_path: str | Path | None = None, metadata: str = 'trace'
) -> Scheduler:
    """The scheduler ``name`` (one of SCHEDULER_NAMES); ``dnn`` loads the surrogate."""
    predictor = surrogate_predictor(model_path)[0] if name == 'dnn' else None
    return make_scheduler(name, predictor=predictor, seed=seed, metadata=metadata)
