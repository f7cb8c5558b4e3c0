r"""Input distributions of a reliability query, physically checked, mapped from standard space.

Every random input is one independent marginal :math:`X = T(U)`, :math:`U \sim N(0, 1)`:

- normal :math:`m + s\,w`, lognormal :math:`e^{\mu + \sigma w}` (given by the variable's own
  mean and std) and uniform :math:`a + (b - a)\Phi(w)`;
- truncated to the intersection of the requested bounds (``truncated_normal``) and the
  variable's physically possible range, by :math:`w = \Phi^{-1}(\Phi(w_a) +
  (\Phi(w_b) - \Phi(w_a))\Phi(u))`, evaluated from the nearer tail so that ``u`` up to about 37
  keeps its precision.

A distribution that puts more than :data:`MAX_UNPHYSICAL_MASS` of its probability outside the
physical range (a negative speed, a damping ratio above 0.5, ...) is refused; a smaller mass is
cut off and reported as ``truncated_mass``. A fixed value or a uniform range must lie inside
the physical range.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
from scipy import special

from app.bounds import Bounds
from app.errors import InvalidInput


@dataclass(frozen=True)
class Normal:
    """Normal distribution (mean, std in the variable's unit)."""

    distribution: ClassVar[str] = "normal"
    mean: float
    std: float


@dataclass(frozen=True)
class TruncatedNormal:
    """Normal truncated to ``[low, high]`` (either bound ``None``: not truncated there)."""

    distribution: ClassVar[str] = "truncated_normal"
    mean: float
    std: float
    low: float | None
    high: float | None


@dataclass(frozen=True)
class Uniform:
    """Uniform on ``[low, high]``."""

    distribution: ClassVar[str] = "uniform"
    low: float
    high: float


@dataclass(frozen=True)
class LogNormal:
    """Lognormal given by the mean and std of the variable itself (not of its log)."""

    distribution: ClassVar[str] = "lognormal"
    mean: float
    std: float


@dataclass(frozen=True)
class Fixed:
    """A deterministic value."""

    distribution: ClassVar[str] = "fixed"
    value: float


#: A requested input distribution (``distribution`` names its kind as the API does).
Dist = Normal | TruncatedNormal | Uniform | LogNormal | Fixed

#: Largest probability a distribution may put outside the physical range before it is refused.
MAX_UNPHYSICAL_MASS = 0.01


def lognormal_parameters(mean: float, std: float) -> tuple[float, float]:
    r"""``(mu, sigma)`` of :math:`\ln X` for a lognormal ``X`` with ``mean`` and ``std``.

    :math:`\sigma^2 = \ln(1 + (s/m)^2)`, :math:`\mu = \ln m - \sigma^2/2`, without overflow
    for a tiny mean.

    Raises
    ------
    InvalidInput
        If the parameters are not finite.
    """
    ratio = std / mean
    if ratio > 1e150:
        sigma2 = 2.0 * math.log(ratio) + math.log1p(ratio**-2)
    else:
        sigma2 = math.log1p(ratio**2)
    mu = math.log(mean) - 0.5 * sigma2
    if not (math.isfinite(mu) and math.isfinite(sigma2)) or sigma2 <= 0.0:
        raise InvalidInput("lognormal: mean and std give no finite log-normal parameters")
    return mu, math.sqrt(sigma2)


def _bound(value: float, open_end: bool, up: bool) -> float:
    """The closed bound next to an open end of a physical range."""
    if not open_end:
        return value
    return math.nextafter(value, -math.inf if up else math.inf)


@dataclass(frozen=True)
class Marginal:
    """One random input: ``kind`` (normal, lognormal, uniform), base parameters, truncation.

    ``loc, scale`` are ``m, s`` (normal), ``mu, sigma`` of the log (lognormal) or ``a, b``
    (uniform); ``low, high`` the truncation in the variable's unit; ``w_low, w_high`` the
    truncation as normal scores of the base distribution; ``truncated_mass`` the base
    probability outside ``[low, high]``, ``unphysical_mass`` the part of the requested
    distribution the physical range cut off.
    """

    name: str
    kind: str
    loc: float
    scale: float
    low: float
    high: float
    w_low: float
    w_high: float
    truncated_mass: float
    unphysical_mass: float

    def _score(self, x: np.ndarray) -> np.ndarray:
        """Normal score of the (untruncated) base distribution at ``x``."""
        if self.kind == "normal":
            return (x - self.loc) / self.scale
        if self.kind == "lognormal":
            with np.errstate(divide="ignore"):
                return (np.log(x) - self.loc) / self.scale
        fraction = np.clip((x - self.loc) / (self.scale - self.loc), 0.0, 1.0)
        return special.ndtri(fraction)

    def _value(self, w: np.ndarray) -> np.ndarray:
        if self.kind == "normal":
            return self.loc + self.scale * w
        if self.kind == "lognormal":
            return np.exp(self.loc + self.scale * w)
        return self.loc + (self.scale - self.loc) * special.ndtr(w)

    def from_standard(self, u: np.ndarray) -> np.ndarray:
        """The variable at standard normal ``u`` (any shape), inside ``[low, high]``."""
        if self.truncated_mass == 0.0:
            w = u
        else:
            pa, pb = special.ndtr(self.w_low), special.ndtr(self.w_high)
            qb = special.ndtr(-self.w_high)
            inner = pb - pa
            w = np.empty_like(u, dtype=np.float64)
            low = u <= 0.0
            w[low] = special.ndtri(pa + inner * special.ndtr(u[low]))
            high = ~low
            w[high] = -special.ndtri(qb + inner * special.ndtr(-u[high]))
        return np.clip(self._value(w), self.low, self.high)

    def cdf(self, x: float) -> float:
        """:math:`P(X \\le x)` of the truncated distribution."""
        if x < self.low:
            return 0.0
        if x >= self.high:
            return 1.0
        pa, pb = special.ndtr(self.w_low), special.ndtr(self.w_high)
        w = float(self._score(np.asarray(x)))
        return float(np.clip((special.ndtr(w) - pa) / (pb - pa), 0.0, 1.0))

    def mass_outside(self, low: float, high: float) -> float:
        """Probability outside ``[low, high]``."""
        return float(min(1.0, max(0.0, self.cdf(math.nextafter(low, -math.inf))
                                  + 1.0 - self.cdf(high))))


def make_marginal(name: str, dist: Dist, physical: Bounds) -> Marginal | float:
    """The :class:`Marginal` of ``dist`` (a ``float`` for a fixed value), physically checked.

    Raises
    ------
    InvalidInput
        A fixed value or uniform range outside ``physical``, or a distribution with more than
        :data:`MAX_UNPHYSICAL_MASS` of its probability outside it; the message names the
        variable and the range.
    """
    where = f"variables.{name}"
    lo = _bound(physical.low, physical.low_open, up=False)
    hi = _bound(physical.high, physical.high_open, up=True)
    if isinstance(dist, Fixed):
        if not physical.contains(dist.value):
            raise InvalidInput(f"{where}: value {dist.value:.6g} is outside the physically "
                               f"possible range {physical.text()}")
        return float(dist.value)
    if isinstance(dist, Uniform):
        if not (physical.contains(dist.low) and physical.contains(dist.high)):
            raise InvalidInput(f"{where}: uniform [{dist.low:.6g}, {dist.high:.6g}] reaches "
                               f"outside the physically possible range {physical.text()}")
        return Marginal(name, "uniform", dist.low, dist.high, dist.low, dist.high,
                        -math.inf, math.inf, 0.0, 0.0)
    if isinstance(dist, LogNormal):
        try:
            loc, scale = lognormal_parameters(dist.mean, dist.std)
        except InvalidInput as exc:
            raise InvalidInput(f"{where}.{exc.detail}") from None
        kind = "lognormal"
        low, high = max(lo, 0.0), hi  # a lognormal is positive whatever the range
    else:
        kind, loc, scale = "normal", dist.mean, dist.std
        low, high = lo, hi
        if isinstance(dist, TruncatedNormal):
            low = max(lo, dist.low) if dist.low is not None else lo
            high = min(hi, dist.high) if dist.high is not None else hi
    if not low < high:
        raise InvalidInput(f"{where}: the truncation bounds leave nothing inside the "
                           f"physically possible range {physical.text()}")
    base = Marginal(name, kind, loc, scale, -math.inf, math.inf, -math.inf, math.inf, 0.0,
                    0.0)
    w_low = float(base._score(np.asarray(low))) if low > -math.inf else -math.inf
    w_high = float(base._score(np.asarray(high))) if high < math.inf else math.inf
    inside = float(special.ndtr(w_high) - special.ndtr(w_low))
    if not math.isfinite(inside) or inside <= 0.0:
        raise InvalidInput(f"{where}: the {dist.distribution} distribution has no probability "
                           f"inside the physically possible range {physical.text()}")
    # share of the requested distribution (after its own truncation) that is unphysical
    requested_low = dist.low if isinstance(dist, TruncatedNormal) else None
    requested_high = dist.high if isinstance(dist, TruncatedNormal) else None
    w_req_low = (float(base._score(np.asarray(requested_low))) if requested_low is not None
                 else -math.inf)
    w_req_high = (float(base._score(np.asarray(requested_high))) if requested_high is not None
                  else math.inf)
    requested = float(special.ndtr(w_req_high) - special.ndtr(w_req_low))
    unphysical = max(0.0, 1.0 - inside / requested) if requested > 0 else 1.0
    if unphysical > MAX_UNPHYSICAL_MASS:
        raise InvalidInput(
            f"{where}: the {dist.distribution} distribution puts {unphysical:.2%} of its "
            f"probability outside the physically possible range {physical.text()} (at most "
            f"{MAX_UNPHYSICAL_MASS:.0%} is cut off); choose one that stays inside it"
        )
    return Marginal(name, kind, loc, scale, low, high, w_low, w_high, 1.0 - inside,
                    unphysical)
