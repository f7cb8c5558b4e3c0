r"""Predictive surrogate: the distribution of every response of one passage, not one number.

Online, the irregularity sample of a passage is unknown, so a response :math:`y` of one
passage is a random variable for given inputs :math:`x = (E, \zeta, M_c, v)`. Each output is
modelled as lognormal,

.. math::

    \ln y = \mu(x) + \sigma_a(x)\,\varepsilon, \qquad \varepsilon \sim N(0, 1),

    \mu(x) = \ln y_{ref}(x) + \beta_0 + \beta^T \ln u_c + n_\mu(u_c),
    \qquad \ln \sigma_a^2(x) = n_\sigma(u_c) + \ln 2 + \gamma_E,

with both networks clipped to the range of their outputs over the training inputs,
:math:`y_{ref}` and the physics inputs :math:`u = (K, \zeta, M_c, v)` of
:mod:`simcore.surrogate.physics` (:math:`u_c` the columns the output uses), a power law
:math:`\beta` fitted by least squares (it carries the trend beyond the data, so no output
saturates), and two Bayesian-regularised tanh networks: :math:`n_\mu` on the residual of the
power law and :math:`n_\sigma` on the log squared residual of :math:`n_\mu`
(:math:`E[\ln \chi^2_1] = -\ln 2 - \gamma_E`, hence the offset; Harvey 1976).
The surrogate's own error :math:`\sigma_e` (log scale, one number per output) is what the
held-out residuals show beyond :math:`\sigma_a` (:meth:`PredictiveSurrogate.calibrate`).
The predictive distribution of one passage is lognormal with location :math:`\mu` and scale
:math:`\sigma = \sqrt{\sigma_a^2 + \sigma_e^2}`; the expected response over irregularity
samples is :math:`\exp(\mu + \sigma_a^2 / 2)`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy import special
from sklearn.base import BaseEstimator, RegressorMixin
from sklearn.utils import Tags
from sklearn.utils.validation import check_is_fitted, validate_data

from simcore.montecarlo.schema import DEFAULT_OUTPUTS, PARAMETER_COLUMNS
from simcore.surrogate.bayesian import BayesianRegularizationRegressor
from simcore.surrogate.network import FloatArray, TanhNetwork
from simcore.surrogate.physics import (
    REFERENCE_INPUTS,
    PhysicsScaling,
    ReferenceKind,
    reference_kind,
)

#: :math:`-E[\ln \chi^2_1] = \ln 2 + \gamma_E`: offset of the log-variance regression.
LOG_CHI2_OFFSET = float(np.log(2.0) + np.euler_gamma)
#: Normal quantile of the two-sided 90 % interval.
Z_95 = float(special.ndtri(0.95))
#: Fewest training samples: the power law of an output has up to 5 coefficients
#: (:math:`\beta_0` and one per physics input), one more leaves a residual to model.
MIN_SAMPLES = 6


@dataclass(frozen=True)
class OutputModel:
    """The fitted pieces of one output (see the module docstring).

    Attributes
    ----------
    name : str
        Output column.
    kind : ReferenceKind
        Normalisation of the output.
    columns : tuple of int
        Columns of the physics inputs :math:`u` the networks and the power law see.
    power_law : ndarray, shape (len(columns) + 1,)
        :math:`(\\beta_0, \\beta)`.
    mean : TanhNetwork
        :math:`n_\\mu` on :math:`u_c`.
    log_variance : TanhNetwork
        :math:`n_\\sigma` on :math:`u_c`.
    mean_bounds, log_variance_bounds : tuple of float
        Range of each network's output over the training inputs. Predictions are clipped to
        it, so beyond the data the networks add at most what they added within it and the
        power law alone carries the trend (no exponential run-away of a tanh sum whose
        terms cancel inside the data but not outside).
    """

    name: str
    kind: ReferenceKind
    columns: tuple[int, ...]
    power_law: FloatArray
    mean: TanhNetwork
    log_variance: TanhNetwork
    mean_bounds: tuple[float, float]
    log_variance_bounds: tuple[float, float]

    def to_state(self) -> dict[str, Any]:
        """JSON values and arrays (the bundle's form, :mod:`simcore.surrogate.bundle`)."""
        return {
            "name": self.name, "kind": self.kind, "columns": list(self.columns),
            "power_law": self.power_law,
            "mean": self.mean.to_state(), "log_variance": self.log_variance.to_state(),
            "mean_bounds": np.array(self.mean_bounds),
            "log_variance_bounds": np.array(self.log_variance_bounds),
        }

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> OutputModel:
        """Inverse of :meth:`to_state`.

        Raises
        ------
        ValueError
            For an unknown reference kind.
        """
        kind = state["kind"]
        if kind not in REFERENCE_INPUTS:
            raise ValueError(f"output {state['name']!r}: unknown reference kind {kind!r}")
        mean_low, mean_high = state["mean_bounds"]
        var_low, var_high = state["log_variance_bounds"]
        return cls(
            str(state["name"]), kind, tuple(int(c) for c in state["columns"]),
            np.asarray(state["power_law"], dtype=np.float64),
            TanhNetwork.from_state(state["mean"]), TanhNetwork.from_state(state["log_variance"]),
            (float(mean_low), float(mean_high)), (float(var_low), float(var_high)),
        )

    def correction(self, uc: FloatArray) -> FloatArray:
        """:math:`n_\\mu(u_c)`, clipped to its training range."""
        return np.clip(self.mean.predict(uc), *self.mean_bounds)

    def passage_variance(self, uc: FloatArray) -> FloatArray:
        """:math:`\\sigma_a^2(u_c)`, the network clipped to its training range."""
        log_var = np.clip(self.log_variance.predict(uc), *self.log_variance_bounds)
        return np.exp(log_var + LOG_CHI2_OFFSET)


@dataclass(frozen=True)
class PredictiveDistribution:
    """Lognormal predictive distribution of one passage per sample and output ``(n, k)``.

    Attributes
    ----------
    log_location : ndarray
        :math:`\\mu` (log of the output's unit).
    log_scale_passage : ndarray
        :math:`\\sigma_a`, the irregularity scatter of one passage.
    log_scale : ndarray
        :math:`\\sigma = \\sqrt{\\sigma_a^2 + \\sigma_e^2}`, with the surrogate's error.
    """

    log_location: FloatArray
    log_scale_passage: FloatArray
    log_scale: FloatArray

    @property
    def expected(self) -> FloatArray:
        """Expected response over irregularity samples, :math:`e^{\\mu + \\sigma_a^2/2}`."""
        return np.exp(self.log_location + 0.5 * self.log_scale_passage**2)

    def columns(self, indices: Sequence[int]) -> PredictiveDistribution:
        """The distribution of the outputs at ``indices`` only."""
        picked = list(indices)
        return PredictiveDistribution(self.log_location[:, picked],
                                      self.log_scale_passage[:, picked],
                                      self.log_scale[:, picked])

    def quantile(self, q: float) -> FloatArray:
        """Quantile ``q`` of one passage's response (with the surrogate's error)."""
        return np.exp(self.log_location + float(special.ndtri(q)) * self.log_scale)


class PredictiveSurrogate(RegressorMixin, BaseEstimator):
    """Physics-normalised lognormal surrogate of every output (module docstring).

    Parameters
    ----------
    physics : PhysicsScaling or None
        Closed-form constants of the bridge and train; ``None`` takes the paper's bridge and
        train (the config defaults).
    outputs : sequence of str
        Output names, in the column order of the targets given to :meth:`fit`.
    hidden : int
        Hidden neurons of the mean network of each bridge response (displacement, deck
        acceleration).
    index_hidden : int
        Hidden neurons of the mean network of each vehicle index (dominated by the unknown
        irregularity sample, so a small network learns all there is; it keeps the graph fast).
    variance_hidden : int
        Hidden neurons of each log-variance network.
    max_epochs : int
        Epoch cap of every network.
    random_state : int or None
        Seeds the networks' initial weights (output ``j`` uses ``random_state + 2 j``).

    Attributes
    ----------
    physics_ : PhysicsScaling
    models_ : list of OutputModel
    surrogate_log_std_ : ndarray, shape (k,)
        :math:`\\sigma_e` per output (zero until :meth:`calibrate`).
    n_features_in_ : int
        Always 4, the columns of :data:`~simcore.montecarlo.schema.PARAMETER_COLUMNS`.
    """

    def __init__(
        self,
        physics: PhysicsScaling | None = None,
        outputs: Sequence[str] = DEFAULT_OUTPUTS,
        hidden: int = 10,
        index_hidden: int = 3,
        variance_hidden: int = 2,
        max_epochs: int = 1000,
        random_state: int | None = None,
    ) -> None:
        self.physics = physics
        self.outputs = outputs
        self.hidden = hidden
        self.index_hidden = index_hidden
        self.variance_hidden = variance_hidden
        self.max_epochs = max_epochs
        self.random_state = random_state

    def fit(self, X: ArrayLike, Y: ArrayLike) -> PredictiveSurrogate:
        """Fit on raw features ``X`` (n, 4) and positive raw targets ``Y`` (n, k); returns ``self``.

        ``X`` holds :data:`~simcore.montecarlo.schema.PARAMETER_COLUMNS` (E [Pa], damping [1],
        car-body mass [kg], speed [km/h]). A 1-D ``Y`` is one output, and :meth:`predict`
        then returns a 1-D array as well.

        Raises
        ------
        ValueError
            If ``X`` has fewer than :data:`MIN_SAMPLES` rows, another number of columns than 4,
            or a value that is not positive; if a target is not positive, or ``Y`` has another
            width than ``outputs``.
        """
        x, y = validate_data(
            self, X, Y, dtype=np.float64, multi_output=True, y_numeric=True,
            ensure_min_samples=MIN_SAMPLES,
        )
        _check_features(x)
        self._one_d_target = y.ndim == 1
        y = y.reshape(len(y), -1)
        _check_targets(y, len(self.outputs))
        self.physics_ = self.physics or _default_physics()
        u = self.physics_.inputs(x)
        seed = self.random_state
        self.models_ = [
            self._fit_output(name, x, u, y[:, j], None if seed is None else seed + 2 * j)
            for j, name in enumerate(self.outputs)
        ]
        self.surrogate_log_std_ = np.zeros(len(self.outputs))
        return self

    def _fit_output(self, name: str, x: FloatArray, u: FloatArray, y: FloatArray,
                    seed: int | None) -> OutputModel:
        kind = reference_kind(name)
        columns = REFERENCE_INPUTS[kind]
        target = np.log(y) - self.physics_.log_reference(x, kind)
        design = _power_design(u[:, columns])
        power_law: FloatArray = np.linalg.lstsq(design, target, rcond=None)[0].astype(float)
        residual = target - design @ power_law
        size = self.index_hidden if kind == "none" else self.hidden
        mean = self._network(size, seed).fit(u[:, columns], residual)
        fitted = mean.predict(u[:, columns])
        left = residual - fitted
        floor = 1e-12 * float(np.mean(left**2)) + 1e-300
        log_variance = self._network(self.variance_hidden, None if seed is None else seed + 1)
        log_variance.fit(u[:, columns], np.log(left**2 + floor))
        fitted_log_var = log_variance.predict(u[:, columns])
        return OutputModel(
            name, kind, columns, power_law, mean.network_, log_variance.network_,
            (float(fitted.min()), float(fitted.max())),
            (float(fitted_log_var.min()), float(fitted_log_var.max())),
        )

    def _network(self, hidden: int, seed: int | None) -> BayesianRegularizationRegressor:
        return BayesianRegularizationRegressor(
            hidden=hidden, max_epochs=self.max_epochs, random_state=seed
        )

    def calibrate(self, X: ArrayLike, Y: ArrayLike) -> PredictiveSurrogate:
        """Set :math:`\\sigma_e` from held-out data ``(X, Y)``; returns ``self``.

        :math:`\\sigma_e^2 = \\max(0, \\overline{r^2} - \\overline{\\sigma_a^2})` per output, with
        :math:`r` the held-out log residual of :math:`\\mu`.

        Raises
        ------
        ValueError
            For inputs as :meth:`predict_distribution` rejects them, a target that is not
            positive, or ``Y`` of another width than ``outputs``.
        """
        check_is_fitted(self, "models_")
        x, y = validate_data(
            self, X, Y, dtype=np.float64, multi_output=True, y_numeric=True, reset=False
        )
        _check_features(x)
        y = y.reshape(len(y), -1)
        _check_targets(y, len(self.outputs))
        dist = self.predict_distribution(x)
        residual = np.log(y) - dist.log_location
        excess = np.mean(residual**2, axis=0) - np.mean(dist.log_scale_passage**2, axis=0)
        self.surrogate_log_std_ = np.sqrt(np.clip(excess, 0.0, None))
        return self

    def predict_distribution(self, X: ArrayLike) -> PredictiveDistribution:
        """Predictive distribution of one passage at raw features ``X`` (n, 4).

        Raises
        ------
        ValueError
            If ``X`` has another number of columns than in :meth:`fit` or a value that is not
            positive.
        """
        check_is_fitted(self, "models_")
        x: FloatArray = validate_data(self, X, dtype=np.float64, reset=False)
        _check_features(x)
        u = self.physics_.inputs(x)
        location, scale_a = [], []
        for model in self.models_:
            uc = u[:, model.columns]
            location.append(self.physics_.log_reference(x, model.kind)
                            + _power_design(uc) @ model.power_law + model.correction(uc))
            scale_a.append(np.sqrt(model.passage_variance(uc)))
        mu, sigma_a = np.column_stack(location), np.column_stack(scale_a)
        sigma = np.sqrt(sigma_a**2 + self.surrogate_log_std_**2)
        return PredictiveDistribution(mu, sigma_a, sigma)

    def predict(self, X: ArrayLike) -> FloatArray:
        """Expected responses ``(n, k)`` over irregularity samples at raw features ``X``.

        ``(n,)`` after a fit on a 1-D ``Y``.
        """
        expected = self.predict_distribution(X).expected
        return expected[:, 0] if self._one_d_target else expected

    def to_state(self) -> dict[str, Any]:
        """Parameters and fitted state as JSON values and arrays (:mod:`simcore.surrogate.bundle`).

        Raises
        ------
        sklearn.exceptions.NotFittedError
            Before :meth:`fit`.
        """
        check_is_fitted(self, "models_")
        params = {name: value for name, value in self.get_params().items() if name != "physics"}
        return {
            "params": {**params, "outputs": list(self.outputs)},
            "physics": None if self.physics is None else self.physics.to_dict(),
            "fitted_physics": self.physics_.to_dict(),
            "models": [model.to_state() for model in self.models_],
            "surrogate_log_std": self.surrogate_log_std_,
            "one_d_target": self._one_d_target,
        }

    @classmethod
    def from_state(cls, state: dict[str, Any]) -> PredictiveSurrogate:
        """The fitted surrogate of :meth:`to_state`: same predictions to the last bit.

        Raises
        ------
        ValueError
            If the outputs, output models and :math:`\\sigma_e` differ in number.
        """
        params = state["params"]
        physics = state["physics"]
        model = cls(physics=None if physics is None else PhysicsScaling.from_dict(physics),
                    **{**params, "outputs": tuple(params["outputs"])})
        model.physics_ = PhysicsScaling.from_dict(state["fitted_physics"])
        model.models_ = [OutputModel.from_state(item) for item in state["models"]]
        model.surrogate_log_std_ = np.asarray(state["surrogate_log_std"], dtype=np.float64)
        model._one_d_target = bool(state["one_d_target"])
        model.n_features_in_ = len(PARAMETER_COLUMNS)
        sizes = {len(model.outputs), len(model.models_), model.surrogate_log_std_.size}
        if len(sizes) != 1:
            raise ValueError(f"{len(model.outputs)} outputs, {len(model.models_)} output models "
                             f"and {model.surrogate_log_std_.size} surrogate errors")
        return model

    def __sklearn_tags__(self) -> Tags:
        """Positive inputs and targets, one or more outputs."""
        tags = super().__sklearn_tags__()
        tags.input_tags.positive_only = True
        tags.target_tags.positive_only = True
        tags.target_tags.multi_output = True
        return tags


def _check_targets(y: FloatArray, n_outputs: int) -> None:
    """Raise ``ValueError`` unless ``y`` is ``(n, n_outputs)`` positive targets."""
    if y.shape[1] != n_outputs:
        raise ValueError(f"Y has {y.shape[1]} columns for {n_outputs} outputs")
    if np.any(y <= 0):
        raise ValueError("every target must be positive (the surrogate is lognormal)")


def _check_features(x: FloatArray) -> None:
    """Raise ``ValueError`` unless ``x`` is ``(n, 4)`` physical features, all > 0."""
    if x.shape[1] != len(PARAMETER_COLUMNS):
        raise ValueError(
            f"X has {x.shape[1]} feature(s); PredictiveSurrogate takes the "
            f"{len(PARAMETER_COLUMNS)} features {', '.join(PARAMETER_COLUMNS)}"
        )
    if np.any(x <= 0.0):
        raise ValueError(
            "Negative values in data passed to PredictiveSurrogate (or zeros): "
            f"{', '.join(PARAMETER_COLUMNS)} must all be > 0"
        )


def _power_design(uc: FloatArray) -> FloatArray:
    """Least-squares design ``[1, ln u_c]`` of the power law."""
    return np.column_stack([np.ones(len(uc)), np.log(uc)])


def _default_physics() -> PhysicsScaling:
    from simcore.config import BridgeConfig, Car31Train

    return PhysicsScaling.for_passage(BridgeConfig(), Car31Train())


__all__ = [
    "LOG_CHI2_OFFSET",
    "MIN_SAMPLES",
    "OutputModel",
    "PredictiveDistribution",
    "PredictiveSurrogate",
    "Z_95",
]
