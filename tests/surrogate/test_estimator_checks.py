"""scikit-learn's estimator checks on every trainer, and the same contract for the predictive
surrogate on physical data (its inputs are the four passage parameters, all > 0, which the
checks' random data are not).

Small networks and iteration caps keep the checks fast; the numbers of the trainers at their
defaults are pinned elsewhere (test_trainers.py, test_predictive.py, test_shipped_model.py).
"""

import pickle
from pathlib import Path

import numpy as np
import pytest
from sklearn.base import BaseEstimator, clone
from sklearn.utils.estimator_checks import parametrize_with_checks

from simcore.montecarlo.dataset import read_dataset
from simcore.montecarlo.schema import PARAMETER_COLUMNS
from simcore.surrogate import (
    BayesianRegularizationRegressor,
    GaussianProcessSurrogateRegressor,
    LevenbergMarquardtRegressor,
    MLPSurrogateRegressor,
    MultiOutputSurrogate,
)
from simcore.surrogate.predictive import MIN_SAMPLES, PredictiveSurrogate

REPO = Path(__file__).resolve().parents[2]
TRAINING = REPO / "models" / "paper-23m" / "datasets" / "envelope-n2000-seed1.csv"
#: One bridge response (normalised by the static deflection) and one vehicle index (not
#: normalised): both branches of the predictive surrogate.
OUTPUTS = ("max_midspan_displacement_m", "max_wheel_unloading_rate")

#: Why the generic checks that fit do not apply to the predictive surrogate.
PHYSICAL_INPUTS = (
    "PredictiveSurrogate fits only the 4 passage parameters (E, zeta, M_c, v), all > 0; the "
    "check fits random data of another width or with a zero (test_predictive_surrogate_* "
    "checks the same property on physical data)"
)
#: Checks of PredictiveSurrogate that fit the checks' own data (every check not listed here,
#: e.g. get_params/set_params, clone, NotFittedError, 1 sample, 1 feature, negative inputs,
#: passes).
PREDICTIVE_EXPECTED_FAILURES = {
    name: PHYSICAL_INPUTS
    for name in (
        "check_dict_unchanged",
        "check_dont_overwrite_parameters",
        "check_dtype_object",
        "check_estimators_dtypes",
        "check_estimators_fit_returns_self",
        "check_estimators_nan_inf",
        "check_estimators_overwrite_params",
        "check_estimators_pickle",
        "check_f_contiguous_array_estimator",
        "check_fit2d_predict1d",
        "check_fit_check_is_fitted",
        "check_fit_idempotent",
        "check_fit_score_takes_y",
        "check_methods_sample_order_invariance",
        "check_methods_subset_invariance",
        "check_n_features_in",
        "check_n_features_in_after_fitting",
        "check_pipeline_consistency",
        "check_readonly_memmap_input",
        "check_regressor_data_not_an_array",
        "check_regressor_multioutput",
        "check_regressors_int",
        "check_regressors_train",
        "check_supervised_y_2d",
    )
}


def expected_failed_checks(estimator: BaseEstimator) -> dict[str, str]:
    """Checks that do not apply to ``estimator``, with the reason."""
    if isinstance(estimator, PredictiveSurrogate):
        return PREDICTIVE_EXPECTED_FAILURES
    return {}


@parametrize_with_checks(
    # check_regressors_train wants R^2 > 0.5 on its 200 x 10 data: these reach 0.80-0.82
    # (the GP 0.998); 2 hidden neurons and 15 epochs would not
    [
        BayesianRegularizationRegressor(hidden=3, max_epochs=15, random_state=0),
        LevenbergMarquardtRegressor(hidden=3, max_epochs=15, random_state=0),
        MLPSurrogateRegressor(hidden=3, max_iter=20, random_state=0),
        GaussianProcessSurrogateRegressor(n_restarts_optimizer=0, max_iter=1, random_state=0),
        MultiOutputSurrogate(BayesianRegularizationRegressor(hidden=3, max_epochs=15,
                                                             random_state=0)),
        PredictiveSurrogate(outputs=OUTPUTS[:1], hidden=2, index_hidden=1, variance_hidden=1,
                            max_epochs=5, random_state=0),
    ],
    expected_failed_checks=expected_failed_checks,
    xfail_strict=True,
)
@pytest.mark.filterwarnings("ignore::sklearn.exceptions.ConvergenceWarning")
def test_scikit_learn_estimator_checks(estimator, check) -> None:
    if getattr(check, "func", check).__name__ not in expected_failed_checks(estimator):
        check(estimator)
        return
    # An expected failure (xfail, strict: a check that starts to pass fails the test) is
    # reported by its message alone: formatting its traceback through sklearn's 5000-line
    # estimator_checks.py costs pytest about 1 s per check.
    try:
        check(estimator)
    except Exception as error:
        raise AssertionError(f"{type(error).__name__}: {error}") from None


@pytest.fixture(scope="module")
def passages() -> tuple[np.ndarray, np.ndarray]:
    """80 committed car31 passages: the 4 parameters and two positive outputs."""
    data = read_dataset(TRAINING)
    return data.matrix(list(PARAMETER_COLUMNS))[:80], data.matrix(list(OUTPUTS))[:80]


def small_surrogate() -> PredictiveSurrogate:
    return PredictiveSurrogate(outputs=OUTPUTS, hidden=3, index_hidden=2, variance_hidden=1,
                               max_epochs=20, random_state=0)


@pytest.fixture(scope="module")
def fitted(passages) -> PredictiveSurrogate:
    x, y = passages
    return small_surrogate().fit(x, y)


def test_predictive_surrogate_fit_keeps_parameters_and_is_idempotent(passages, fitted) -> None:
    x, y = passages
    model = small_surrogate()
    params = model.get_params()
    assert model.fit(x, y) is model, "fit returns self"
    assert model.get_params() == params, "fit must not change the parameters"
    np.testing.assert_array_equal(model.predict(x), fitted.predict(x),
                                  err_msg="two fits with one seed: bit-identical predictions")
    model.fit(x, y)
    np.testing.assert_array_equal(model.predict(x), fitted.predict(x),
                                  err_msg="a refit starts from scratch")
    refit = clone(fitted).fit(x.tolist(), y.tolist())
    np.testing.assert_array_equal(refit.predict(x), fitted.predict(x),
                                  err_msg="lists fit as arrays")
    assert fitted.n_features_in_ == 4


def test_predictive_surrogate_predictions_are_per_row(passages, fitted) -> None:
    x, _ = passages
    before = {name: pickle.dumps(value) for name, value in vars(fitted).items()}
    full = fitted.predict(x)
    assert full.shape == (len(x), len(OUTPUTS))
    order = np.random.default_rng(0).permutation(len(x))
    # rows are independent: only the BLAS blocking of the batch may differ, at rounding level
    np.testing.assert_allclose(fitted.predict(x[order]), full[order], rtol=1e-12,
                               err_msg="sample-order invariance")
    batches = np.vstack([fitted.predict(x[i:i + 7]) for i in range(0, len(x), 7)])
    np.testing.assert_allclose(batches, full, rtol=1e-12, err_msg="subset invariance")
    np.testing.assert_allclose(fitted.predict(np.asfortranarray(x)), full, rtol=1e-12)
    after = {name: pickle.dumps(value) for name, value in vars(fitted).items()}
    assert after == before, "predict must not change the fitted state"
    restored = pickle.loads(pickle.dumps(fitted))
    np.testing.assert_array_equal(restored.predict(x), full, err_msg="pickle round trip")


def test_predictive_surrogate_one_dimensional_target(passages, fitted) -> None:
    x, y = passages
    single = PredictiveSurrogate(outputs=OUTPUTS[:1], hidden=3, index_hidden=2,
                                 variance_hidden=1, max_epochs=20, random_state=0)
    one_d = clone(single).fit(x, y[:, 0]).predict(x)
    two_d = clone(single).fit(x, y[:, :1]).predict(x)
    assert one_d.shape == (len(x),) and two_d.shape == (len(x), 1)
    np.testing.assert_array_equal(one_d, two_d[:, 0])
    np.testing.assert_array_equal(one_d, fitted.predict(x)[:, 0],
                                  err_msg="output 0 does not depend on the other outputs")


def test_predictive_surrogate_rejects_invalid_inputs(passages, fitted) -> None:
    x, y = passages
    with pytest.raises(ValueError, match=f"minimum of {MIN_SAMPLES} is required"):
        small_surrogate().fit(x[:MIN_SAMPLES - 1], y[:MIN_SAMPLES - 1])
    with pytest.raises(ValueError, match="3 feature"):
        small_surrogate().fit(x[:, :3], y)
    for bad in (np.nan, np.inf, 0.0, -1.0):
        x_bad = x.copy()
        x_bad[3, 1] = bad
        with pytest.raises(ValueError):
            small_surrogate().fit(x_bad, y)
        with pytest.raises(ValueError):
            fitted.predict(x_bad)
    with pytest.raises(ValueError, match="expecting 4 features"):
        fitted.predict(x[:, :3])
    with pytest.raises(ValueError, match="columns"):
        small_surrogate().fit(x, y[:, :1])
    with pytest.raises(ValueError, match="columns"):
        clone(fitted).fit(x, y).calibrate(x, y[:, :1])
    with pytest.raises(ValueError, match="positive"):
        clone(fitted).fit(x, y).calibrate(x, -y)


def test_multi_output_surrogate_one_dimensional_target() -> None:
    rng = np.random.default_rng(1)
    x = rng.uniform(-1.0, 1.0, size=(60, 2))
    y = np.sin(2.0 * x[:, 0]) + x[:, 1]
    template = BayesianRegularizationRegressor(hidden=3, max_epochs=30, random_state=4)
    one_d = MultiOutputSurrogate(template).fit(x, y)
    two_d = MultiOutputSurrogate(template).fit(x, y[:, None])
    assert one_d.n_outputs_ == two_d.n_outputs_ == 1
    assert one_d.predict(x).shape == (60,) and two_d.predict(x).shape == (60, 1)
    single = clone(template).fit(x, y).predict(x)
    np.testing.assert_array_equal(one_d.predict(x), single,
                                  err_msg="column 0 keeps the template's seed")
