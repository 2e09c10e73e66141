"""Chi-square innovation gate for relative measurements.

Symbols: nu = z - h(x_i, x_j) the innovation (bearing wrapped); B = H_i P_i H_i^T,
A = H_j P_j H_j^T, R the measurement noise (2x2 each); S an innovation covariance;
NIS = nu^T S^-1 nu, chi-square with 2 degrees of freedom when S is the innovation's
true covariance.

Which S? The DMV update itself uses S(omega) = B/omega + A/(1 - omega) + R, which
blows up as omega* -> 1 (then every measurement would pass, although K -> 0 means it
also does nothing). We gate with an omega-free S instead, chosen by
:class:`GateCovariance`:

* ``PLAIN`` (default): S = B + A + R, the innovation covariance when the errors of
  i and j are uncorrelated -- the usual EKF gate, and the tightest. When the unknown
  cross-covariance P_ij is not zero the true covariance is
  B + A + R + H_i P_ij H_j^T + H_j P_ji H_i^T (H_i's position block is -H_j's, so
  positively correlated position errors make it smaller than S, negatively
  correlated ones larger), and the false-rejection rate differs from 1 - probability.
* ``BOUND``: S = 2 B + 2 A + R = S(1/2). The discorrelated bound (seed paper,
  footnote 1) holds for every omega in (0, 1), so S(omega) >= the true innovation
  covariance whatever P_ij is, and the false-rejection rate is at most
  1 - probability; the price is a looser gate. omega = 1/2 treats i and j alike.

For 2 degrees of freedom the chi-square quantile is closed form:
threshold = -2 ln(1 - probability) (0.997 -> 11.62).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

from dmv_sched.core import _checks
from dmv_sched.core.errors import CoreError


class GateCovariance(enum.Enum):
    """The innovation covariance a :class:`Gate` tests with (see the module docstring)."""

    PLAIN = 'plain'  # S = B + A + R
    BOUND = 'bound'  # S = 2 B + 2 A + R


@dataclass(frozen=True)
class Gate:
    """Reject a measurement when its NIS exceeds the chi-square(2) quantile of ``probability``.

    Attributes:
        probability: acceptance probability of a consistent measurement, in (0, 1);
            ``None`` turns the gate off (default 0.997, the 3-sigma mass).
        covariance: which S the NIS uses (default :attr:`GateCovariance.PLAIN`).

    """

    probability: float | None = 0.997
    covariance: GateCovariance = GateCovariance.PLAIN

    def __post_init__(self) -> None:
        """Validate the probability and the covariance mode."""
        if self.probability is not None:
            p = _checks.finite_scalar('probability', self.probability, '1')
            if not 0.0 < p < 1.0:
                raise CoreError(f'probability must be in (0, 1) or None (off); got {p!r}')
            object.__setattr__(self, 'probability', p)
        if not isinstance(self.covariance, GateCovariance):
            try:
                object.__setattr__(self, 'covariance', GateCovariance(self.covariance))
            except ValueError as err:
                raise CoreError(
                    f'covariance must be one of {[c.value for c in GateCovariance]}; '
                    f'got {self.covariance!r}'
                ) from err

    @property
    def enabled(self) -> bool:
        """True unless ``probability`` is None."""
        return self.probability is not None

    @property
    def threshold(self) -> float:
        """chi-square(2) quantile of ``probability``: -2 ln(1 - p) (inf when off)."""
        if self.probability is None:
            return math.inf
        return -2.0 * math.log1p(-self.probability)

    @property
    def weight(self) -> float:
        """Factor k of S = k (B + A) + R: 1 for PLAIN, 2 for BOUND."""
        return 1.0 if self.covariance is GateCovariance.PLAIN else 2.0


def nis2(nu0, nu1, s11, s12, s22):
    """nu^T S^-1 nu for a symmetric 2x2 S (floats or arrays)."""
    return (s22 * nu0 * nu0 - 2.0 * s12 * nu0 * nu1 + s11 * nu1 * nu1) / (s11 * s22 - s12 * s12)
