r"""skl2onnx converter of :class:`~simcore.surrogate.predictive.PredictiveSurrogate`.

Importing this module registers the converter, so ``skl2onnx.to_onnx`` writes the model;
:func:`predictive_onnx_model` does it with the artifact's names and checks. The graph takes
raw ``features`` ``[N, 4]`` (E [Pa], damping [1], car-body mass [kg], speed [km/h]) and
returns four ``[N, k]`` float64 tensors: ``responses`` (expected value), ``log_location``
(:math:`\mu`), ``log_scale_passage`` (:math:`\sigma_a`) and ``log_scale`` (:math:`\sigma`).

Every affine piece is folded into a few matrices, so the graph is short and fast
(one ``Log``, three small ``MatMul``, one ``Tanh`` over all networks' hidden units):

.. math::

    \ln u = \ln x \, A + a_0, \qquad
    \mu_{lin} = \ln x \, (A B + R_x) + \ln(M_c + M_u) R_m + c, \qquad
    h = \tanh(u W_1 + b_1),

    \mu = \mu_{lin} + [h W_\mu + b_\mu], \qquad
    \sigma_a^2 = \exp([h W_\sigma + b_\sigma] + \ln 2 + \gamma_E),

with the networks' min-max scalings folded into :math:`W_1, b_1` and
:math:`W_\mu, b_\mu, W_\sigma, b_\sigma`, and :math:`[\cdot]` the clipping of each network to
its training range (``Min`` / ``Max``).
"""

from __future__ import annotations

from typing import Any

import numpy as np
import onnx
from onnx import TensorProto
from skl2onnx import to_onnx, update_registered_converter
from skl2onnx.common.data_types import DoubleTensorType

from simcore.surrogate.network import FloatArray, TanhNetwork
from simcore.surrogate.predictive import LOG_CHI2_OFFSET, PredictiveSurrogate

INPUT_NAME = "features"
#: Graph outputs, in order.
OUTPUT_NAMES: tuple[str, ...] = ("responses", "log_location", "log_scale_passage", "log_scale")
OPSET = 17
#: ONNX IR version matching opset 17, readable by every onnxruntime >= 1.13.
IR_VERSION = 8
_ALIAS = "SimcorePredictiveSurrogate"
_E, _ZETA, _MASS, _SPEED = range(4)


def _shape_calculator(operator: Any) -> None:
    n = operator.inputs[0].get_first_dimension()
    k = len(operator.raw_operator.models_)
    for output in operator.outputs:
        output.type = DoubleTensorType([n, k])


def _parser(scope: Any, model: PredictiveSurrogate, inputs: list[Any],
            custom_parsers: Any = None) -> list[Any]:
    operator = scope.declare_local_operator(_ALIAS, model)
    operator.inputs = inputs
    outputs = [scope.declare_local_variable(name, DoubleTensorType()) for name in OUTPUT_NAMES]
    operator.outputs.extend(outputs)
    return outputs


def folded_constants(model: PredictiveSurrogate) -> dict[str, FloatArray]:
    """The graph's matrices (module docstring) from a fitted ``model``."""
    physics, models = model.physics_, model.models_
    k = len(models)
    log_u = np.zeros((4, 4))
    log_u[_E, 0], log_u[_SPEED, 0] = -0.5, 1.0  # K = v / (3.6 c_f sqrt(E) d)
    log_u[_ZETA, 1] = log_u[_MASS, 2] = log_u[_SPEED, 3] = 1.0
    log_u0 = np.array([-np.log(3.6 * physics.frequency_coeff * physics.car_length_m), 0, 0, 0])
    power = np.zeros((4, k))
    power0 = np.zeros(k)
    ref_x, ref_m, ref0 = np.zeros((4, k)), np.zeros((1, k)), np.zeros(k)
    for j, out in enumerate(models):
        power[list(out.columns), j] = out.power_law[1:]
        power0[j] = out.power_law[0]
        if out.kind == "static_deflection":
            ref_x[_E, j], ref_m[0, j], ref0[j] = -1.0, 1.0, np.log(physics.static_coeff)
        elif out.kind == "static_acceleration":
            omega2 = (2 * np.pi * physics.frequency_coeff) ** 2
            ref_m[0, j], ref0[j] = 1.0, np.log(physics.static_coeff * omega2)
    nets = [(out.mean, out.columns) for out in models]
    nets += [(out.log_variance, out.columns) for out in models]
    w1, b1 = zip(*(_folded_hidden(net, cols) for net, cols in nets), strict=True)
    sizes = [net.n_hidden for net, _ in nets]
    w2 = np.zeros((sum(sizes), 2 * k))
    b2 = np.zeros(2 * k)
    start = 0
    for column, (net, _) in enumerate(nets):
        gain = float(net.y_scaling.gain[0])
        w2[start : start + net.n_hidden, column] = net.w2 / gain
        b2[column] = (net.b2 + 1.0) / gain + float(net.y_scaling.data_min[0])
        start += net.n_hidden
    bounds = np.array([out.mean_bounds for out in models] + [out.log_variance_bounds
                                                              for out in models])
    mass_select = np.zeros((4, 1))
    mass_select[_MASS, 0] = 1.0
    return {
        "log_u_matrix": log_u,
        "log_u_offset": log_u0,
        "mu_log_x": log_u @ power + ref_x,
        "mu_log_mass": ref_m,
        "mu_offset": log_u0 @ power + power0 + ref0,
        "mass_select": mass_select,
        "unsprung_mass": np.array([physics.unsprung_mass_kg]),
        "hidden_weights": np.hstack(w1),
        "hidden_bias": np.concatenate(b1),
        "mu_weights": w2[:, :k],
        "mu_bias": b2[:k],
        "mu_low": bounds[:k, 0],
        "mu_high": bounds[:k, 1],
        "log_var_weights": w2[:, k:],
        "log_var_bias": b2[k:],
        "log_var_low": bounds[k:, 0],
        "log_var_high": bounds[k:, 1],
        "log_chi2_offset": np.full(k, LOG_CHI2_OFFSET),
        "surrogate_var": np.asarray(model.surrogate_log_std_, dtype=float) ** 2,
        "half": np.array(0.5),
    }


def _folded_hidden(net: TanhNetwork, columns: tuple[int, ...]) -> tuple[FloatArray, FloatArray]:
    """``(W (4, h), b (h,))`` with ``tanh(u W + b)`` = the network's hidden layer on ``u_c``."""
    gain, low = net.x_scaling.gain, net.x_scaling.data_min
    weights = np.zeros((4, net.n_hidden))
    weights[list(columns), :] = (net.w1 * gain).T
    bias = net.b1 - net.w1 @ (low * gain + 1.0)
    return weights, bias


def _converter(scope: Any, operator: Any, container: Any) -> None:
    model: PredictiveSurrogate = operator.raw_operator
    names: dict[str, str] = {}
    for key, value in folded_constants(model).items():
        names[key] = scope.get_unique_variable_name(key)
        array = np.asarray(value, dtype=np.float64)
        container.add_initializer(names[key], TensorProto.DOUBLE, list(array.shape),
                                  array.ravel().tolist())

    def node(op: str, inputs: list[str], output: str | None = None) -> str:
        result = output or scope.get_unique_variable_name(op.lower())
        container.add_node(op, inputs, [result], name=scope.get_unique_operator_name(op))
        return result

    x = operator.inputs[0].full_name
    responses, location, scale_a, scale = (o.full_name for o in operator.outputs)
    log_x = node("Log", [x])
    u = node("Exp", [node("Gemm", [log_x, names["log_u_matrix"], names["log_u_offset"]])])
    hidden = node("Tanh", [node("Gemm", [u, names["hidden_weights"], names["hidden_bias"]])])
    log_mass = node("Log", [node("Gemm", [x, names["mass_select"], names["unsprung_mass"]])])
    mu_lin = node("Gemm", [log_x, names["mu_log_x"], names["mu_offset"]])
    mu_lin = node("Add", [mu_lin, node("MatMul", [log_mass, names["mu_log_mass"]])])
    def clipped(value: str, low: str, high: str) -> str:
        return node("Max", [node("Min", [value, names[high]]), names[low]])

    mu_net = node("Gemm", [hidden, names["mu_weights"], names["mu_bias"]])
    node("Add", [mu_lin, clipped(mu_net, "mu_low", "mu_high")], location)
    log_var = node("Gemm", [hidden, names["log_var_weights"], names["log_var_bias"]])
    log_var = clipped(log_var, "log_var_low", "log_var_high")
    var_a = node("Exp", [node("Add", [log_var, names["log_chi2_offset"]])])
    node("Sqrt", [var_a], scale_a)
    node("Sqrt", [node("Add", [var_a, names["surrogate_var"]])], scale)
    node("Exp", [node("Add", [location, node("Mul", [var_a, names["half"]])])], responses)


update_registered_converter(
    PredictiveSurrogate, _ALIAS, _shape_calculator, _converter, parser=_parser
)


def predictive_onnx_model(model: PredictiveSurrogate, graph_name: str = "surrogate"
                          ) -> onnx.ModelProto:
    """The ONNX model of a fitted ``model``: input ``features``, outputs :data:`OUTPUT_NAMES`.

    Raises
    ------
    onnx.checker.ValidationError
        If the graph is not valid ONNX (it always is for a fitted model).
    """
    proto = to_onnx(
        model, initial_types=[(INPUT_NAME, DoubleTensorType([None, 4]))], target_opset=OPSET
    )
    if tuple(o.name for o in proto.graph.output) != OUTPUT_NAMES:
        raise RuntimeError(f"skl2onnx renamed the outputs: {proto.graph.output}")
    proto.graph.name = graph_name
    proto.ir_version = IR_VERSION
    proto.producer_name = "simcore"
    onnx.checker.check_model(proto, full_check=True)
    return proto


__all__ = ["INPUT_NAME", "OPSET", "OUTPUT_NAMES", "folded_constants", "predictive_onnx_model"]
