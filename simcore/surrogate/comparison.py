"""Comparison models in the trainers' interface: scikit-learn MLP and a Gaussian process.

Both scale inputs and target to [-1, 1] exactly like the tanh-network trainers, so that the
four models are compared on equal terms (same features, same scaling, same ``fit``/``predict``).
"""

from __future__ import annotations

import warnings
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike
from scipy import optimize
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.exceptions import ConvergenceWarning
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel
from sklearn.neural_network import MLPRegressor
from sklearn.utils.validation import check_is_fitted, validate_data

from simcore.surrogate.network import FloatArray, TanhNetwork
from simcore.surrogate.scaling import MinMaxScaling


def _seed(random_state: np.random.Generator | int | None) -> int:
    """An int seed for scikit-learn from any accepted random-state form."""
    return int(np.random.default_rng(random_state).integers(0, 2**31 - 1))


class MLPSurrogateRegressor(RegressorMixin, BaseEstimator):
    """scikit-learn :class:`~sklearn.neural_network.MLPRegressor`, d-h-1 tanh, L-BFGS.

    Parameters
    ----------
    hidden : int
        Number of tanh neurons in the hidden layer.
    alpha : float
        L2 penalty of scikit-learn's MLP (on the scaled problem).
    max_iter : int
        Maximum L-BFGS iterations.
    random_state : numpy.random.Generator, int or None
        Seeds the initialisation.

    Attributes
    ----------
    network_ : TanhNetwork
        The trained weights with the scaling, exportable like the other trainers'.
    """

    def __init__(
        self,
        hidden: int = 10,
        alpha: float = 1e-5,
        max_iter: int = 2000,
        random_state: np.random.Generator | int | None = None,
    ) -> None:
        self.hidden = hidden
        self.alpha = alpha
        self.max_iter = max_iter
        self.random_state = random_state

    def fit(self, X: ArrayLike, y: ArrayLike) -> MLPSurrogateRegressor:
        """Train on raw inputs ``X`` (n, d) and raw targets ``y`` (n,); returns ``self``."""
        x_arr, y_arr = validate_data(self, X, y, dtype=np.float64, y_numeric=True)
        x_scaling, y_scaling = MinMaxScaling.fit(x_arr), MinMaxScaling.fit(y_arr[:, None])
        mlp = MLPRegressor(
            hidden_layer_sizes=(self.hidden,),
            activation="tanh",
            solver="lbfgs",
            alpha=self.alpha,
            max_iter=self.max_iter,
            random_state=_seed(self.random_state),
        )
        mlp.fit(x_scaling.transform(x_arr), y_scaling.transform(y_arr[:, None])[:, 0])
        self.n_iter_ = mlp.n_iter_
        self.network_ = TanhNetwork(
            x_scaling,
            y_scaling,
            mlp.coefs_[0].T.copy(),
            mlp.intercepts_[0].copy(),
            mlp.coefs_[1][:, 0].copy(),
            float(mlp.intercepts_[1][0]),
        )
        return self

    def predict(self, X: ArrayLike) -> FloatArray:
        """Raw predictions ``(n,)`` for raw inputs ``X`` (n, d)."""
        check_is_fitted(self, "network_")
        return self.network_.predict(validate_data(self, X, dtype=np.float64, reset=False))


@dataclass
class CappedLBFGSB:
    """L-BFGS-B marginal-likelihood optimiser of a Gaussian process with an iteration cap.

    The call of scikit-learn's ``"fmin_l_bfgs_b"`` with ``maxiter`` passed on (scipy's
    default is 15000, so ``max_iter=15000`` gives the same optimum); warns
    :class:`~sklearn.exceptions.ConvergenceWarning` when L-BFGS-B does not converge. A class,
    not a closure, so that the fitted model pickles.

    Attributes
    ----------
    max_iter : int
        Iteration cap of each run.
    iterations : list of int
        Iterations of every run so far (one per optimiser start).
    """

    max_iter: int
    iterations: list[int] = field(default_factory=list)

    def __call__(
        self,
        obj_func: Callable[[FloatArray], tuple[float, FloatArray]],
        initial_theta: FloatArray,
        bounds: FloatArray,
    ) -> tuple[FloatArray, float]:
        """Optimal log hyper-parameters and the objective there (negative log-likelihood)."""
        result = optimize.minimize(
            obj_func,
            initial_theta,
            method="L-BFGS-B",
            jac=True,
            bounds=bounds,
            options={"maxiter": self.max_iter},
        )
        self.iterations.append(int(result.nit))
        if not result.success:
            warnings.warn(
                f"L-BFGS-B stopped after {result.nit} iterations: {result.message}",
                ConvergenceWarning,
                stacklevel=2,
            )
        return result.x, float(result.fun)


class GaussianProcessSurrogateRegressor(RegressorMixin, BaseEstimator):
    """Gaussian process with an anisotropic RBF kernel plus white noise on scaled data.

    Kernel :math:`c^2 \\exp(-\\tfrac12 \\sum_j (\\tilde x_j - \\tilde x'_j)^2 / \\ell_j^2) +
    \\sigma_n^2 \\delta`, hyper-parameters by maximum marginal likelihood. Not exportable to
    the ONNX artifact (comparison only); cost grows as :math:`n^3`.

    Parameters
    ----------
    n_restarts_optimizer : int
        Restarts of the marginal-likelihood optimiser.
    max_iter : int
        Iteration cap of each L-BFGS-B run of the optimiser (:class:`CappedLBFGSB`); the
        default is scipy's.
    random_state : numpy.random.Generator, int or None
        Seeds the optimiser restarts.

    Attributes
    ----------
    gp_ : GaussianProcessRegressor
        The fitted scikit-learn model (on scaled data).
    n_iter_ : int
        L-BFGS-B iterations of the longest optimiser run.
    """

    def __init__(
        self,
        n_restarts_optimizer: int = 1,
        max_iter: int = 15000,
        random_state: np.random.Generator | int | None = None,
    ) -> None:
        self.n_restarts_optimizer = n_restarts_optimizer
        self.max_iter = max_iter
        self.random_state = random_state

    def fit(self, X: ArrayLike, y: ArrayLike) -> GaussianProcessSurrogateRegressor:
        """Train on raw inputs ``X`` (n, d) and raw targets ``y`` (n,); returns ``self``."""
        x_arr, y_arr = validate_data(self, X, y, dtype=np.float64, y_numeric=True)
        self.x_scaling_ = MinMaxScaling.fit(x_arr)
        self.y_scaling_ = MinMaxScaling.fit(y_arr[:, None])
        optimiser = CappedLBFGSB(self.max_iter)
        kernel = ConstantKernel(1.0, (1e-3, 1e5)) * RBF(
            np.ones(x_arr.shape[1]), (1e-2, 1e3)
        ) + WhiteKernel(1e-3, (1e-12, 1.0))
        self.gp_ = GaussianProcessRegressor(
            kernel,
            optimizer=optimiser,
            normalize_y=False,
            n_restarts_optimizer=self.n_restarts_optimizer,
            random_state=_seed(self.random_state),
        )
        self.gp_.fit(
            self.x_scaling_.transform(x_arr), self.y_scaling_.transform(y_arr[:, None])[:, 0]
        )
        self.n_iter_ = max(optimiser.iterations)
        return self

    def predict(self, X: ArrayLike) -> FloatArray:
        """Raw predictive means ``(n,)`` for raw inputs ``X`` (n, d)."""
        check_is_fitted(self, "gp_")
        x_arr: FloatArray = validate_data(self, X, dtype=np.float64, reset=False)
        scaled = self.gp_.predict(self.x_scaling_.transform(x_arr))
        return self.y_scaling_.inverse_transform(scaled[:, None])[:, 0]
