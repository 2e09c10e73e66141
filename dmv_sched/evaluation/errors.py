"""Errors of the evaluation subpackage."""

from dmv_sched.errors import DmvSchedError


class EvaluationError(DmvSchedError, ValueError):
    """An evaluation cannot run as asked (bad option, data without ground truth, ...)."""
