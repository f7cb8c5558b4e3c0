"""One network per output, trained independently on the same features."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike
from sklearn.base import BaseEstimator, RegressorMixin, clone
from sklearn.utils import Tags
from sklearn.utils.validation import check_is_fitted, validate_data

from simcore.surrogate.network import FloatArray, TanhNetwork


class MultiOutputSurrogate(RegressorMixin, BaseEstimator):
    """Fit a clone of ``estimator`` per target column; predict all columns.

    Parameters
    ----------
    estimator : estimator
        Template single-output regressor, e.g.
        :class:`~simcore.surrogate.bayesian.BayesianRegularizationRegressor`. Its
        ``random_state`` (an int) is offset by the column index so that the per-output networks
        start from different, reproducible initial weights.

    Attributes
    ----------
    estimators_ : list of estimators
        One fitted clone per target column.
    n_features_in_ : int
        Number of input features seen in ``fit``.
    n_outputs_ : int
        Number of target columns; a 1-D ``Y`` counts as one column, and ``predict`` then
        returns a 1-D array as well.
    """

    def __init__(self, estimator: BaseEstimator) -> None:
        self.estimator = estimator

    def fit(self, X: ArrayLike, Y: ArrayLike) -> MultiOutputSurrogate:
        """Train on raw inputs ``X`` (n, d) and raw targets ``Y`` (n, k) or (n,); returns self."""
        x_arr, y_arr = validate_data(
            self, X, Y, dtype=np.float64, multi_output=True, y_numeric=True
        )
        self._one_d_target = y_arr.ndim == 1
        y_arr = y_arr.reshape(len(y_arr), -1)
        self.n_outputs_ = y_arr.shape[1]
        self.estimators_ = []
        base_seed = self.estimator.get_params().get("random_state")
        for column in range(y_arr.shape[1]):
            model = clone(self.estimator)
            if isinstance(base_seed, int | np.integer):
                model.set_params(random_state=int(base_seed) + column)
            self.estimators_.append(model.fit(x_arr, y_arr[:, column]))
        return self

    def predict(self, X: ArrayLike) -> FloatArray:
        """Raw predictions ``(n, k)`` for raw inputs ``X`` (n, d); ``(n,)`` after a 1-D fit."""
        check_is_fitted(self, "estimators_")
        x_arr: FloatArray = validate_data(self, X, dtype=np.float64, reset=False)
        prediction = np.column_stack([model.predict(x_arr) for model in self.estimators_])
        return prediction[:, 0] if self._one_d_target else prediction

    def __sklearn_tags__(self) -> Tags:
        """Tags of a regressor that takes 1-D and 2-D targets."""
        tags = super().__sklearn_tags__()
        tags.target_tags.multi_output = True
        return tags

    @property
    def networks_(self) -> list[TanhNetwork]:
        """The per-output tanh networks, for ONNX export.

        Raises
        ------
        TypeError
            If the per-output estimator has no exportable ``network_`` (e.g. a Gaussian process).
        """
        check_is_fitted(self, "estimators_")
        if not all(hasattr(model, "network_") for model in self.estimators_):
            raise TypeError(f"{type(self.estimator).__name__} has no exportable tanh network")
        return [model.network_ for model in self.estimators_]
