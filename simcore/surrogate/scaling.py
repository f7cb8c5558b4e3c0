"""MATLAB ``mapminmax`` scaling of each column to [-1, 1] and back."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


@dataclass(frozen=True)
class MinMaxScaling:
    """Affine map of each column from ``[data_min, data_max]`` to [-1, 1].

    .. math::

        \\tilde x = (x - x_{min})\\, g - 1, \\qquad g = \\frac{2}{x_{max} - x_{min}},

    with :math:`g = 1` for a constant column (as ``mapminmax``, which passes it through shifted).

    Attributes
    ----------
    data_min, data_max : ndarray, shape (k,)
        Column minima and maxima of the fitting data, in the columns' own units.
    """

    data_min: FloatArray
    data_max: FloatArray

    @classmethod
    def fit(cls, data: FloatArray) -> MinMaxScaling:
        """Column ranges of ``data`` (shape ``(n, k)``)."""
        return cls(data.min(axis=0).astype(float), data.max(axis=0).astype(float))

    def to_state(self) -> dict[str, FloatArray]:
        """The column ranges as arrays (the bundle's form, :mod:`simcore.surrogate.bundle`)."""
        return {"data_min": self.data_min, "data_max": self.data_max}

    @classmethod
    def from_state(cls, state: dict[str, FloatArray]) -> MinMaxScaling:
        """Inverse of :meth:`to_state`."""
        return cls(np.asarray(state["data_min"], dtype=np.float64),
                   np.asarray(state["data_max"], dtype=np.float64))

    @property
    def gain(self) -> FloatArray:
        """Scale factor :math:`g` per column [1/unit]."""
        span = self.data_max - self.data_min
        return np.where(span > 0, 2.0 / np.where(span > 0, span, 1.0), 1.0)

    def transform(self, data: FloatArray) -> FloatArray:
        """Raw ``(n, k)`` values to scaled ones."""
        return (data - self.data_min) * self.gain - 1.0

    def inverse_transform(self, scaled: FloatArray) -> FloatArray:
        """Scaled ``(n, k)`` values back to raw ones."""
        return (scaled + 1.0) / self.gain + self.data_min
