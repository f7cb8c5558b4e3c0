r"""Sobol indices of a response by the Saltelli (2010) sampling scheme.

Two independent standard normal matrices :math:`A, B` (``n`` rows) and, per variable
:math:`i`, :math:`A_B^{(i)}` (:math:`A` with column :math:`i` from :math:`B`):

.. math::
    S_i = \frac{E[f(B)(f(A_B^{(i)}) - f(A))]}{V}, \qquad
    S_{T,i} = \frac{E[(f(A) - f(A_B^{(i)}))^2]}{2V}

(Saltelli et al. 2010, Jansen 1999), :math:`V` the variance of :math:`f` over :math:`A` and
:math:`B`; ``n (d + 2)`` evaluations. Intervals are bootstrap percentiles over the rows.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SobolIndices:
    """Estimates and ``(low, high)`` bootstrap intervals, one entry per variable."""

    first_order: np.ndarray
    first_order_interval: np.ndarray
    total: np.ndarray
    total_interval: np.ndarray
    variance: float
    mean: float
    n_evaluations: int


def sobol_indices(
    f: Callable[[np.ndarray], np.ndarray],
    dim: int,
    n: int,
    rng: np.random.Generator,
    n_bootstrap: int = 200,
    level: float = 0.95,
) -> SobolIndices:
    """First-order and total indices of ``f`` (vectorised on standard points ``(m, dim)``)."""
    a = rng.standard_normal((n, dim))
    b = rng.standard_normal((n, dim))
    mixed = np.repeat(a[None, :, :], dim, axis=0)
    for i in range(dim):
        mixed[i, :, i] = b[:, i]
    values = f(np.vstack([a, b, mixed.reshape(-1, dim)]))
    fa, fb, fab = values[:n], values[n : 2 * n], values[2 * n :].reshape(dim, n)

    def indices(rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """First-order and total indices over row subsets ``rows`` ``(r, n)``."""
        a_, b_, ab_ = fa[rows], fb[rows], fab[:, rows]  # (r, n), (r, n), (d, r, n)
        var = np.concatenate([a_, b_], axis=-1).var(axis=-1)  # (r,)
        first = (b_[None] * (ab_ - a_[None])).mean(axis=-1) / var
        total = 0.5 * ((a_[None] - ab_) ** 2).mean(axis=-1) / var
        return first.T, total.T  # (r, d)

    first, total = indices(np.arange(n)[None, :])
    boot = rng.integers(0, n, size=(n_bootstrap, n))
    first_b, total_b = indices(boot)
    tail = 100.0 * (1.0 - level) / 2.0
    q = [tail, 100.0 - tail]
    both = np.concatenate([fa, fb])
    return SobolIndices(
        first_order=first[0],
        first_order_interval=np.percentile(first_b, q, axis=0).T,
        total=total[0],
        total_interval=np.percentile(total_b, q, axis=0).T,
        variance=float(both.var()),
        mean=float(both.mean()),
        n_evaluations=int(values.size),
    )
