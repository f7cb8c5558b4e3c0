"""skl2onnx writes every surrogate estimator; ONNX equals ``predict`` to 1e-9.

Tolerance: ``rtol = 1e-9`` and ``atol = 1e-9`` on targets of order one (observed absolute
errors: ~1e-15 for the tanh networks, ~1e-11 for the Gaussian process), on the training inputs
and on inputs up to half a range outside the training box.
"""

import warnings

import numpy as np
import onnx
import onnxruntime as ort
import pytest
import skl2onnx
from skl2onnx import update_registered_converter
from sklearn.base import BaseEstimator, RegressorMixin, clone
from sklearn.exceptions import ConvergenceWarning

from simcore.surrogate import (
    BayesianRegularizationRegressor,
    GaussianProcessSurrogateRegressor,
    LevenbergMarquardtRegressor,
    MLPSurrogateRegressor,
    MultiOutputSurrogate,
)
from simcore.surrogate.onnx_converters import add_tanh_network, register_converters
from simcore.surrogate.onnx_export import to_onnx_model

RTOL = 1e-9
ATOL = 1e-9
LOW, HIGH = np.array([2.7e10, 0.01, 200.0]), np.array([4.2e10, 0.035, 380.0])


def targets(x: np.ndarray) -> np.ndarray:
    """Two smooth order-one responses of raw inputs, shape (n, 2)."""
    u = (x - LOW) / (HIGH - LOW)
    first = 1.0 + u[:, 0] + 0.5 * np.sin(3.0 * u[:, 2]) + 0.3 * u[:, 1] * u[:, 2]
    return np.column_stack([first, 2.0 + u[:, 0] ** 2 - u[:, 1]])


@pytest.fixture(scope="module")
def data() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Training inputs (200, 3), noisy targets (200, 2), and query inputs in and out of range."""
    rng = np.random.default_rng(0)
    x = rng.uniform(LOW, HIGH, size=(200, 3))
    y = targets(x) + rng.normal(0.0, 0.01, size=(200, 2))
    span = HIGH - LOW
    outside = rng.uniform(LOW - 0.5 * span, HIGH + 0.5 * span, size=(300, 3))
    return x, y, np.vstack([x, outside])


ESTIMATORS = {
    "lm": (LevenbergMarquardtRegressor(max_epochs=50, random_state=0), 200, 1),
    "br": (BayesianRegularizationRegressor(max_epochs=50, random_state=0), 200, 1),
    "multi-br": (
        MultiOutputSurrogate(BayesianRegularizationRegressor(max_epochs=30, random_state=0)),
        200,
        2,
    ),
    "mlp": (MLPSurrogateRegressor(max_iter=200, random_state=0), 200, 1),
    # the GP is O(n^3): 120 points keep its fit short
    "gp": (GaussianProcessSurrogateRegressor(n_restarts_optimizer=0, random_state=0), 120, 1),
}


@pytest.fixture(scope="module", params=list(ESTIMATORS))
def fitted(request, data) -> tuple[BaseEstimator, int]:
    """A fitted estimator of each kind and its number of outputs."""
    estimator, n_train, n_outputs = ESTIMATORS[request.param]
    x, y, _ = data
    target = y[:n_train] if n_outputs == 2 else y[:n_train, 0]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ConvergenceWarning)  # few epochs / iterations on purpose
        return clone(estimator).fit(x[:n_train], target), n_outputs


def run(model: onnx.ModelProto, x: np.ndarray) -> np.ndarray:
    session = ort.InferenceSession(model.SerializeToString(), providers=["CPUExecutionProvider"])
    return session.run(None, {session.get_inputs()[0].name: x})[0]


def test_skl2onnx_to_onnx_equals_predict(fitted, data) -> None:
    estimator, n_outputs = fitted
    x, _, query = data
    model = skl2onnx.to_onnx(estimator, x[:1])
    got = run(model, query)
    assert got.dtype == np.float64, "float64 responses"
    assert got.shape == (len(query), n_outputs), "responses stay 2-D: [N, k]"
    np.testing.assert_allclose(
        got,
        estimator.predict(query).reshape(len(query), n_outputs),
        rtol=RTOL,
        atol=ATOL,
        err_msg="ONNX must equal the estimator, inside and outside the training range",
    )


def test_contract_graph(fitted, data) -> None:
    estimator, n_outputs = fitted
    _, _, query = data
    model = to_onnx_model(estimator, graph_name="test")
    onnx.checker.check_model(model, full_check=True)
    assert [i.name for i in model.graph.input] == ["features"], "input named features"
    assert [o.name for o in model.graph.output] == ["responses"], "output named responses"
    assert [(o.domain, o.version) for o in model.opset_import] == [("", 17)], "opset 17 only"
    assert model.ir_version == 8, "IR 8: readable by onnxruntime >= 1.13"
    input_type = model.graph.input[0].type.tensor_type
    assert input_type.elem_type == onnx.TensorProto.DOUBLE, "float64 input"
    assert [d.dim_param or d.dim_value for d in input_type.shape.dim] == ["N", 3], "[N, d]"
    output_dims = model.graph.output[0].type.tensor_type.shape.dim
    assert [d.dim_param or d.dim_value for d in output_dims] == ["N", n_outputs], "[N, k]"
    np.testing.assert_allclose(
        run(model, query),
        estimator.predict(query).reshape(len(query), n_outputs),
        rtol=RTOL,
        atol=ATOL,
    )
    assert run(model, query[:1]).shape == (1, n_outputs), "dynamic batch: one row works"


def test_float32_input_is_refused(data) -> None:
    x, y, _ = data
    estimator = LevenbergMarquardtRegressor(max_epochs=5, random_state=0).fit(x, y[:, 0])
    with pytest.raises(RuntimeError, match="DoubleTensorType"):
        skl2onnx.to_onnx(estimator, x[:1].astype(np.float32))


def test_registering_again_is_harmless(data) -> None:
    x, y, _ = data
    estimator = BayesianRegularizationRegressor(max_epochs=5, random_state=0).fit(x, y[:, 0])
    register_converters()
    register_converters()
    got = run(skl2onnx.to_onnx(estimator, x[:1]), x)
    np.testing.assert_allclose(got[:, 0], estimator.predict(x), rtol=RTOL, atol=ATOL)


class LogInputNetwork(RegressorMixin, BaseEstimator):
    """A network trained on log-features: the helper's use for a transformed input."""

    def fit(self, X, y):
        self.inner_ = BayesianRegularizationRegressor(max_epochs=20, random_state=0)
        self.inner_.fit(np.log(X), y)
        self.n_features_in_ = X.shape[1]
        return self

    def predict(self, X):
        return self.inner_.predict(np.log(X))


def _log_input_shape(operator) -> None:
    operator.outputs[0].type = operator.inputs[0].type.__class__([None, 1])


def _convert_log_input(scope, operator, container) -> None:
    logged = scope.get_unique_variable_name("logged")
    container.add_node(
        "Log", [operator.inputs[0].full_name], [logged], name=scope.get_unique_operator_name("Log")
    )
    add_tanh_network(
        scope,
        container,
        operator.raw_operator.inner_.network_,
        logged,
        operator.outputs[0].full_name,
    )


def test_add_tanh_network_reads_any_input_variable(data) -> None:
    update_registered_converter(
        LogInputNetwork, "TestLogInputNetwork", _log_input_shape, _convert_log_input
    )
    x, y, query = data
    estimator = LogInputNetwork().fit(x, y[:, 0])
    inside = query[(query > 0).all(axis=1)]
    model = to_onnx_model(estimator)
    np.testing.assert_allclose(
        run(model, inside)[:, 0], estimator.predict(inside), rtol=RTOL, atol=ATOL
    )
