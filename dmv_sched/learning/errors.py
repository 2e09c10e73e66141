"""Errors of :mod:`dmv_sched.learning`.

Lower-level errors (``OSError``, onnxruntime's exceptions, JSON decoding errors) are translated
into :class:`LearningError` at the boundary of the subpackage, with the path or value that
failed and what to do about it.
"""

from dmv_sched.errors import DmvSchedError


class LearningError(DmvSchedError):
    """The surrogate cannot be trained, exported, loaded or evaluated on the given input."""
