"""skl2onnx converters and shape calculators for the surrogate estimators.

Importing this module registers, with :func:`skl2onnx.update_registered_converter`, a shape
calculator and a converter for

- :class:`~simcore.surrogate.bayesian.BayesianRegularizationRegressor`,
  :class:`~simcore.surrogate.levenberg_marquardt.LevenbergMarquardtRegressor` and
  :class:`~simcore.surrogate.comparison.MLPSurrogateRegressor`: their fitted ``network_`` (a
  :class:`~simcore.surrogate.network.TanhNetwork`), written by :func:`add_tanh_network`;
- :class:`~simcore.surrogate.comparison.GaussianProcessSurrogateRegressor`: its input scaling,
  skl2onnx's own converter of the inner :class:`~sklearn.gaussian_process.GaussianProcessRegressor`
  (in double precision) and its output de-scaling;
- :class:`~simcore.surrogate.multioutput.MultiOutputSurrogate`: one sub-graph per fitted
  estimator (whatever its registered converter), concatenated column by column;
- :class:`TanhNetworkStack`: bare networks, one output column each (what
  :func:`simcore.surrogate.onnx_export.build_onnx_model` exports).

After that, ``skl2onnx.to_onnx(estimator, X)`` converts any of them; every graph takes raw
float64 inputs ``[N, d]`` and returns raw float64 responses ``[N, k]`` (``k = 1`` for a
single-output estimator), evaluating the same operations as ``estimator.predict``. Only
float64 inputs are accepted (the weights are float64). Registering again (re-importing, or
calling :func:`register_converters`) overwrites the registration with the same functions.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from onnx import TensorProto
from skl2onnx import get_model_alias, update_registered_converter
from skl2onnx.common.data_types import DoubleTensorType
from skl2onnx.common.utils import check_input_and_output_numbers, check_input_and_output_types
from sklearn.gaussian_process import GaussianProcessRegressor

from simcore.surrogate.bayesian import BayesianRegularizationRegressor
from simcore.surrogate.comparison import GaussianProcessSurrogateRegressor, MLPSurrogateRegressor
from simcore.surrogate.levenberg_marquardt import LevenbergMarquardtRegressor
from simcore.surrogate.multioutput import MultiOutputSurrogate
from simcore.surrogate.network import FloatArray, TanhNetwork
from simcore.surrogate.scaling import MinMaxScaling


@dataclass(frozen=True)
class TanhNetworkStack:
    """Fitted tanh networks on the same raw features, one output column each.

    Not a trainer: it only lets skl2onnx convert networks that were trained elsewhere (e.g. the
    ``networks()`` of a trained surrogate bundle).

    Attributes
    ----------
    networks : tuple of TanhNetwork
        One network per output, in output order, all with the same number of inputs.
    """

    networks: tuple[TanhNetwork, ...]

    def __post_init__(self) -> None:
        """Check there is at least one network and that all take the same number of inputs.

        Raises
        ------
        ValueError
            If ``networks`` is empty or the networks' input widths differ.
        """
        if not self.networks:
            raise ValueError("at least one network is needed")
        if len({net.x_scaling.data_min.size for net in self.networks}) != 1:
            raise ValueError("all networks must take the same number of inputs")

    @property
    def n_features_in_(self) -> int:
        """Number of raw input features."""
        return int(self.networks[0].x_scaling.data_min.size)


def _add_constant(scope: Any, container: Any, hint: str, value: FloatArray | float) -> str:
    """Add a float64 initializer under a unique name derived from ``hint``; return the name."""
    array = np.asarray(value, dtype=np.float64)
    name = scope.get_unique_variable_name(hint)
    container.add_initializer(name, TensorProto.DOUBLE, list(array.shape), array.ravel().tolist())
    return str(name)


def _add_node(scope: Any, container: Any, op_type: str, inputs: list[str], hint: str) -> str:
    """Add one node with a fresh output ``hint``-named variable; return the output name."""
    output = scope.get_unique_variable_name(hint)
    container.add_node(op_type, inputs, [output], name=scope.get_unique_operator_name(op_type))
    return str(output)


def _add_input_scaling(
    scope: Any, container: Any, scaling: MinMaxScaling, input_name: str, output_name: str
) -> None:
    """Nodes of ``scaling.transform``: ``(x - x_min) * g - 1``, written to ``output_name``."""
    shifted = _add_node(
        scope,
        container,
        "Sub",
        [input_name, _add_constant(scope, container, "x_min", scaling.data_min)],
        "x_shift",
    )
    gained = _add_node(
        scope,
        container,
        "Mul",
        [shifted, _add_constant(scope, container, "x_gain", scaling.gain)],
        "x_gained",
    )
    container.add_node(
        "Sub",
        [gained, _add_constant(scope, container, "one", 1.0)],
        [output_name],
        name=scope.get_unique_operator_name("Sub"),
    )


def _add_output_descaling(
    scope: Any, container: Any, scaling: MinMaxScaling, scaled_name: str, output_name: str
) -> None:
    """Nodes of ``scaling.inverse_transform``: ``(y + 1) / g + y_min`` into ``output_name``."""
    one = _add_constant(scope, container, "one", 1.0)
    shifted = _add_node(scope, container, "Add", [scaled_name, one], "y_shift")
    ranged = _add_node(
        scope,
        container,
        "Div",
        [shifted, _add_constant(scope, container, "y_gain", scaling.gain)],
        "y_ranged",
    )
    container.add_node(
        "Add",
        [ranged, _add_constant(scope, container, "y_min", scaling.data_min)],
        [output_name],
        name=scope.get_unique_operator_name("Add"),
    )


def add_tanh_network(
    scope: Any, container: Any, network: TanhNetwork, input_name: str, output_name: str
) -> None:
    """Add the nodes of one :class:`~simcore.surrogate.network.TanhNetwork` inside a converter.

    The nodes evaluate ``network.predict`` in the same order of operations,

    ``Sub(x_min) -> Mul(gain) -> Sub(1) -> MatMul(W1^T) -> Add(b1) -> Tanh -> MatMul(w2)
    -> Add(b2) -> Add(1) -> Div(gain_y) -> Add(y_min)``,

    so the output equals the numpy prediction to rounding (~1e-12 relative).

    Parameters
    ----------
    scope : skl2onnx.common._topology.Scope
        The ``scope`` a skl2onnx converter receives; every initializer, intermediate variable
        and node gets a fresh name from it, so the function can be called several times in
        one graph.
    container : skl2onnx.common._container.ModelComponentContainer
        The ``container`` a skl2onnx converter receives; nodes and float64 initializers are
        added to it.
    network : TanhNetwork
        The fitted network (raw inputs in, raw target out; its scaling is part of the nodes).
    input_name : str
        Name of an existing float64 variable ``[N, d]`` with ``d`` the network's input width,
        e.g. ``operator.inputs[0].full_name`` or the output of nodes the caller added before
        (a transformed input); it is read as the network's raw input.
    output_name : str
        Name of the float64 variable ``[N, 1]`` to produce, e.g.
        ``operator.outputs[0].full_name`` or a fresh ``scope.get_unique_variable_name(...)``.
        It must not be produced by any other node.
    """
    scaled = scope.get_unique_variable_name("x_scaled")
    _add_input_scaling(scope, container, network.x_scaling, input_name, scaled)
    linear = _add_node(
        scope,
        container,
        "MatMul",
        [scaled, _add_constant(scope, container, "w1", network.w1.T)],
        "z_lin",
    )
    z = _add_node(
        scope, container, "Add", [linear, _add_constant(scope, container, "b1", network.b1)], "z"
    )
    hidden = _add_node(scope, container, "Tanh", [z], "hidden")
    y_linear = _add_node(
        scope,
        container,
        "MatMul",
        [hidden, _add_constant(scope, container, "w2", network.w2[:, None])],
        "y_lin",
    )
    y_scaled = _add_node(
        scope,
        container,
        "Add",
        [y_linear, _add_constant(scope, container, "b2", np.array([network.b2]))],
        "y_scaled",
    )
    _add_output_descaling(scope, container, network.y_scaling, y_scaled, output_name)


def _set_output_columns(operator: Any, n_columns: int) -> None:
    """Shared shape calculation: one float64 input ``[N, d]``, output ``[N, n_columns]``."""
    check_input_and_output_numbers(operator, input_count_range=1, output_count_range=1)
    check_input_and_output_types(operator, good_input_types=[DoubleTensorType])
    batch = operator.inputs[0].get_first_dimension()
    operator.outputs[0].type = DoubleTensorType([batch, n_columns])


def _single_output_shape(operator: Any) -> None:
    """Shape calculator of the single-output estimators: ``[N, d] -> [N, 1]``."""
    _set_output_columns(operator, 1)


def _convert_network_regressor(scope: Any, operator: Any, container: Any) -> None:
    """Converter of an estimator whose fitted state is one ``network_``."""
    add_tanh_network(
        scope,
        container,
        operator.raw_operator.network_,
        operator.inputs[0].full_name,
        operator.outputs[0].full_name,
    )


def _convert_gaussian_process(scope: Any, operator: Any, container: Any) -> None:
    """Converter of the GP surrogate: scaling, skl2onnx's GP converter (double), de-scaling."""
    model: GaussianProcessSurrogateRegressor = operator.raw_operator
    width = model.x_scaling_.data_min.size
    batch = operator.inputs[0].get_first_dimension()
    scaled_input = scope.declare_local_variable("gp_input", DoubleTensorType([batch, width]))
    _add_input_scaling(
        scope, container, model.x_scaling_, operator.inputs[0].full_name, scaled_input.onnx_name
    )
    scaled_mean = scope.declare_local_variable("gp_mean", DoubleTensorType([batch, 1]))
    inner = scope.declare_local_operator(get_model_alias(GaussianProcessRegressor), model.gp_)
    inner.inputs.append(scaled_input)
    inner.outputs.append(scaled_mean)
    _add_output_descaling(
        scope, container, model.y_scaling_, scaled_mean.onnx_name, operator.outputs[0].full_name
    )


def _multi_output_shape(operator: Any) -> None:
    """Shape calculator of :class:`MultiOutputSurrogate`: one column per fitted estimator."""
    _set_output_columns(operator, len(operator.raw_operator.estimators_))


def _convert_multi_output(scope: Any, operator: Any, container: Any) -> None:
    """One sub-operator per fitted estimator (its own registered converter), concatenated."""
    batch = operator.inputs[0].get_first_dimension()
    columns = []
    for estimator in operator.raw_operator.estimators_:
        column = scope.declare_local_variable("column", DoubleTensorType([batch, 1]))
        inner = scope.declare_local_operator(get_model_alias(type(estimator)), estimator)
        inner.inputs = operator.inputs
        inner.outputs.append(column)
        columns.append(column.onnx_name)
    container.add_node(
        "Concat",
        columns,
        [operator.outputs[0].full_name],
        name=scope.get_unique_operator_name("Concat"),
        axis=1,
    )


def _stack_shape(operator: Any) -> None:
    """Shape calculator of :class:`TanhNetworkStack`: one column per network."""
    _set_output_columns(operator, len(operator.raw_operator.networks))


def _convert_stack(scope: Any, operator: Any, container: Any) -> None:
    """One :func:`add_tanh_network` per network, concatenated."""
    columns = []
    for network in operator.raw_operator.networks:
        column = scope.get_unique_variable_name("column")
        add_tanh_network(scope, container, network, operator.inputs[0].full_name, column)
        columns.append(column)
    container.add_node(
        "Concat",
        columns,
        [operator.outputs[0].full_name],
        name=scope.get_unique_operator_name("Concat"),
        axis=1,
    )


#: (estimator class, skl2onnx alias, shape calculator, converter) of every registration.
REGISTRATIONS: Sequence[tuple[type, str, Any, Any]] = (
    (
        BayesianRegularizationRegressor,
        "SimcoreBayesianRegularizationRegressor",
        _single_output_shape,
        _convert_network_regressor,
    ),
    (
        LevenbergMarquardtRegressor,
        "SimcoreLevenbergMarquardtRegressor",
        _single_output_shape,
        _convert_network_regressor,
    ),
    (
        MLPSurrogateRegressor,
        "SimcoreMLPSurrogateRegressor",
        _single_output_shape,
        _convert_network_regressor,
    ),
    (
        GaussianProcessSurrogateRegressor,
        "SimcoreGaussianProcessSurrogateRegressor",
        _single_output_shape,
        _convert_gaussian_process,
    ),
    (
        MultiOutputSurrogate,
        "SimcoreMultiOutputSurrogate",
        _multi_output_shape,
        _convert_multi_output,
    ),
    (TanhNetworkStack, "SimcoreTanhNetworkStack", _stack_shape, _convert_stack),
)


def register_converters() -> None:
    """Register (or re-register, idempotently) every converter of :data:`REGISTRATIONS`."""
    for model, alias, shape_fct, convert_fct in REGISTRATIONS:
        update_registered_converter(model, alias, shape_fct, convert_fct, overwrite=True)


register_converters()
