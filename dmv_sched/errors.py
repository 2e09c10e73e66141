"""The package's base exception.

Every error dmv_sched raises on purpose derives from :class:`DmvSchedError`, so
callers can tell our clear, actionable errors apart from bugs. Each subpackage
defines its own subclasses in its ``errors.py``.
"""


class DmvSchedError(Exception):
    """Base class of all errors raised by dmv_sched."""
