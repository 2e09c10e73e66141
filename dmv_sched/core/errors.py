"""Errors raised by :mod:`dmv_sched.core`."""

from dmv_sched.errors import DmvSchedError


class CoreError(DmvSchedError, ValueError):
    """Invalid input to the estimation core.

    The message names the argument, quotes the offending value and says what
    was expected, e.g. ``P_i must be symmetric positive definite; got
    eigenvalues [...]; pass a covariance (3x3, m^2/rad^2)``.
    """
