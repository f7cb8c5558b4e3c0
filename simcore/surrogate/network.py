"""One-hidden-layer tanh network: parameters, forward pass, analytic Jacobian, initialisation.

The network maps scaled inputs :math:`\\tilde x \\in [-1, 1]^d` to a scaled target
:math:`\\tilde y \\in [-1, 1]`,

.. math::

    \\tilde y = w_2^T \\tanh(W_1 \\tilde x + b_1) + b_2,

and :class:`TanhNetwork` wraps it with the MATLAB ``mapminmax`` scaling of inputs and target,
so that it takes and returns raw SI values. The flat parameter vector is ordered
``[W_1 (row-major, h x d), b_1 (h), w_2 (h), b_2 (1)]``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from simcore.surrogate.scaling import MinMaxScaling

FloatArray = NDArray[np.float64]


def n_weights(n_inputs: int, n_hidden: int) -> int:
    """Number of weights and biases :math:`N_w = h (d + 2) + 1` of a d-h-1 network."""
    return n_hidden * (n_inputs + 2) + 1


def unpack(
    params: FloatArray, n_inputs: int, n_hidden: int
) -> tuple[FloatArray, FloatArray, FloatArray, float]:
    """Split the flat parameter vector into ``(W1 (h, d), b1 (h,), w2 (h,), b2)``."""
    h, d = n_hidden, n_inputs
    w1 = params[: h * d].reshape(h, d)
    b1 = params[h * d : h * d + h]
    w2 = params[h * d + h : h * d + 2 * h]
    return w1, b1, w2, float(params[-1])


def fast_tanh(z: FloatArray) -> FloatArray:
    """:math:`\\tanh z = 1 - 2 / (e^{2z} + 1)`: SIMD ``exp`` makes it ~3x faster than ``np.tanh``.

    Absolute error below 1e-15; used inside the training loops only.
    """
    with np.errstate(over="ignore"):
        return 1.0 - 2.0 / (np.exp(2.0 * z) + 1.0)


def forward(params: FloatArray, xs: FloatArray, n_hidden: int) -> tuple[FloatArray, FloatArray]:
    """Scaled outputs ``(n,)`` and hidden activations ``(n, h)`` for scaled inputs ``(n, d)``."""
    w1, b1, w2, b2 = unpack(params, xs.shape[1], n_hidden)
    hidden = fast_tanh(xs @ w1.T + b1)
    return hidden @ w2 + b2, hidden


def jacobian(params: FloatArray, xs: FloatArray, hidden: FloatArray) -> FloatArray:
    """Analytic Jacobian :math:`\\partial \\tilde y_i / \\partial p_k`, shape ``(n, N_w)``.

    Parameters
    ----------
    params : ndarray, shape (N_w,)
        Flat parameter vector.
    xs : ndarray, shape (n, d)
        Scaled inputs.
    hidden : ndarray, shape (n, h)
        Hidden activations from :func:`forward` at ``params``.
    """
    n, d = xs.shape
    h = hidden.shape[1]
    _, _, w2, _ = unpack(params, d, h)
    delta = (1.0 - hidden**2) * w2
    jac = np.empty((n, h * (d + 2) + 1))
    d_w1 = jac[:, : h * d]
    d_w1.shape = (n, h, d)
    np.multiply(delta[:, :, None], xs[:, None, :], out=d_w1)
    jac[:, h * d : h * d + h] = delta
    jac[:, h * d + h : h * d + 2 * h] = hidden
    jac[:, -1] = 1.0
    return jac


def nguyen_widrow(n_inputs: int, n_hidden: int, rng: np.random.Generator) -> FloatArray:
    """Nguyen-Widrow initial parameters for inputs in [-1, 1] (MATLAB ``initnw``).

    Hidden weight rows get random directions and magnitude :math:`0.7 h^{1/d}`, hidden biases
    are spread evenly over ``[-0.7 h^{1/d}, 0.7 h^{1/d}]``; the linear output layer is uniform
    in [-1, 1] as MATLAB's ``rands``.
    """
    magnitude = 0.7 * n_hidden ** (1.0 / n_inputs)
    directions = rng.uniform(-1.0, 1.0, size=(n_hidden, n_inputs))
    w1 = magnitude * directions / np.linalg.norm(directions, axis=1, keepdims=True)
    if n_hidden == 1:
        b1 = np.zeros(1)
    else:
        b1 = magnitude * np.linspace(-1.0, 1.0, n_hidden) * np.sign(w1[:, 0])
    w2 = rng.uniform(-1.0, 1.0, size=n_hidden)
    b2 = rng.uniform(-1.0, 1.0, size=1)
    return np.concatenate([w1.ravel(), b1, w2, b2])


@dataclass(frozen=True)
class TanhNetwork:
    """A trained d-h-1 tanh network with its input and target scaling (raw SI in and out).

    Attributes
    ----------
    x_scaling : MinMaxScaling
        Input scaling to [-1, 1], one entry per feature.
    y_scaling : MinMaxScaling
        Target scaling to [-1, 1], one entry.
    w1 : ndarray, shape (h, d)
    b1 : ndarray, shape (h,)
    w2 : ndarray, shape (h,)
    b2 : float
    """

    x_scaling: MinMaxScaling
    y_scaling: MinMaxScaling
    w1: FloatArray
    b1: FloatArray
    w2: FloatArray
    b2: float

    @classmethod
    def from_params(
        cls, params: FloatArray, n_hidden: int, x_scaling: MinMaxScaling, y_scaling: MinMaxScaling
    ) -> TanhNetwork:
        """Build from a flat parameter vector (copied)."""
        w1, b1, w2, b2 = unpack(params.copy(), x_scaling.data_min.size, n_hidden)
        return cls(x_scaling, y_scaling, w1, b1, w2, b2)

    def to_state(self) -> dict[str, Any]:
        """Scalings and weights as arrays (the bundle's form, :mod:`simcore.surrogate.bundle`)."""
        return {"x_scaling": self.x_scaling.to_state(), "y_scaling": self.y_scaling.to_state(),
                "w1": self.w1, "b1": self.b1, "w2": self.w2, "b2": np.array(self.b2)}

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> TanhNetwork:
        """Inverse of :meth:`to_state`."""
        return cls(MinMaxScaling.from_state(state["x_scaling"]),
                   MinMaxScaling.from_state(state["y_scaling"]),
                   np.asarray(state["w1"], dtype=np.float64),
                   np.asarray(state["b1"], dtype=np.float64),
                   np.asarray(state["w2"], dtype=np.float64), float(state["b2"]))

    @property
    def n_hidden(self) -> int:
        """Number of hidden neurons."""
        return self.b1.size

    def predict(self, x: FloatArray) -> FloatArray:
        """Raw predictions ``(n,)`` for raw inputs ``(n, d)``."""
        hidden = np.tanh(self.x_scaling.transform(x) @ self.w1.T + self.b1)
        scaled = hidden @ self.w2 + self.b2
        return self.y_scaling.inverse_transform(scaled[:, None])[:, 0]
