r"""The random inputs of a query: the surrogate's features and the passage scatter.

Random features and, when the irregularity scatter is included, one more standard normal
variable ``passage_scatter`` :math:`z` span the standard space ``u``; one passage's response
is :math:`\ln y = \mu(x) + \sigma(x) z` (:data:`SCATTER`). Fixed features are constants.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from app.reliability.marginals import Marginal

#: Name of the standard normal passage-scatter variable in ``u``, design points and indices.
SCATTER = "passage_scatter"


@dataclass(frozen=True)
class InputModel:
    """Ordered random inputs (``marginals``, model feature order), constants and the scatter."""

    features: tuple[str, ...]
    marginals: Mapping[str, Marginal]
    fixed: Mapping[str, float]
    scatter: bool

    @property
    def random_features(self) -> tuple[str, ...]:
        """Random features in model order."""
        return tuple(name for name in self.features if name in self.marginals)

    @property
    def names(self) -> tuple[str, ...]:
        """The coordinates of ``u``: random features, then :data:`SCATTER` if included."""
        return self.random_features + ((SCATTER,) if self.scatter else ())

    @property
    def dim(self) -> int:
        """Dimension of the standard space."""
        return len(self.names)

    def feature_matrix(self, u: np.ndarray) -> np.ndarray:
        """Raw features ``(n, n_features)`` at standard points ``u`` ``(n, dim)``."""
        x = np.empty((u.shape[0], len(self.features)), dtype=np.float64)
        j = 0
        for i, name in enumerate(self.features):
            if name in self.marginals:
                x[:, i] = self.marginals[name].from_standard(u[:, j])
                j += 1
            else:
                x[:, i] = self.fixed[name]
        return x

    def physical(self, u: np.ndarray) -> dict[str, float]:
        """Every coordinate of one standard point ``u`` in its physical unit."""
        x = self.feature_matrix(u[None, :])[0]
        out = {name: float(x[i]) for i, name in enumerate(self.features)
               if name in self.marginals}
        if self.scatter:
            out[SCATTER] = float(u[-1])
        return out

    def mass_outside(self, low: Mapping[str, float], high: Mapping[str, float]) -> float:
        """Probability that some feature lies outside ``[low, high]`` (independent inputs)."""
        inside = 1.0
        for name in self.features:
            if name in self.marginals:
                inside *= 1.0 - self.marginals[name].mass_outside(low[name], high[name])
            elif not low[name] <= self.fixed[name] <= high[name]:
                inside = 0.0
        return float(min(1.0, max(0.0, 1.0 - inside)))

    def in_box(self, values: Mapping[str, float], low: Mapping[str, float],
               high: Mapping[str, float]) -> bool:
        """Whether the features in ``values`` lie inside ``[low, high]``."""
        return all(low[k] <= v <= high[k] for k, v in values.items() if k in low)


@functools.lru_cache(maxsize=32)
def standard_normal_nodes(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Gauss-Hermite nodes and weights for :math:`E[f(U)]`, :math:`U \\sim N(0, 1)` (cached,
    read-only)."""
    nodes, weights = np.polynomial.hermite_e.hermegauss(n)
    weights = weights / math.sqrt(2.0 * math.pi)
    nodes.flags.writeable = weights.flags.writeable = False
    return nodes, weights
