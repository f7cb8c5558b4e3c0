"""ONNX export under the artifact contract, through skl2onnx and the project's converters.

The graph follows ``docs/model_artifact.md``: input ``features`` ``[N, d]``, output
``responses`` ``[N, k]``, both ``tensor(double)``, opset 17, IR version 8. It is written by
:func:`skl2onnx.to_onnx` with the converters of :mod:`simcore.surrogate.onnx_converters`, so
each output column evaluates the same operations as its own estimator's prediction (for a tanh
network: input scaling, hidden layer, output layer, de-scaling, see
:func:`~simcore.surrogate.onnx_converters.add_tanh_network`).
"""

from __future__ import annotations

from collections.abc import Sequence

import onnx
import skl2onnx
from skl2onnx.common.data_types import DoubleTensorType
from sklearn.base import BaseEstimator

from simcore.surrogate.network import TanhNetwork
from simcore.surrogate.onnx_converters import TanhNetworkStack

INPUT_NAME = "features"
OUTPUT_NAME = "responses"
OPSET = 17
#: ONNX IR version matching opset 17, readable by every onnxruntime >= 1.13.
IR_VERSION = 8


def to_onnx_model(
    estimator: BaseEstimator | TanhNetworkStack, graph_name: str = "surrogate"
) -> onnx.ModelProto:
    """ONNX model of a fitted estimator, with the artifact's names, opset and IR version.

    Parameters
    ----------
    estimator : estimator or TanhNetworkStack
        A fitted estimator with a converter registered by
        :mod:`simcore.surrogate.onnx_converters` (or by another module), taking
        ``n_features_in_`` raw float64 features.
    graph_name : str
        Name stored in the graph.

    Returns
    -------
    onnx.ModelProto
        Input ``features`` ``[N, d]``, output ``responses`` ``[N, k]``, float64, checked with
        ``onnx.checker.check_model(..., full_check=True)``.
    """
    model = skl2onnx.to_onnx(
        estimator,
        initial_types=[(INPUT_NAME, DoubleTensorType([None, estimator.n_features_in_]))],
        final_types=[(OUTPUT_NAME, None)],
        target_opset=OPSET,
        name=graph_name,
    )
    model.ir_version = IR_VERSION
    for value in (*model.graph.input, *model.graph.output):
        value.type.tensor_type.shape.dim[0].dim_param = "N"  # the dynamic batch, named
    onnx.checker.check_model(model, full_check=True)
    return model


def build_onnx_model(
    networks: Sequence[TanhNetwork], graph_name: str = "surrogate"
) -> onnx.ModelProto:
    """ONNX model predicting the concatenated outputs of ``networks`` from raw inputs.

    Parameters
    ----------
    networks : sequence of TanhNetwork
        One network per output, in output order, all with the same number of inputs.
    graph_name : str
        Name stored in the graph.

    Raises
    ------
    ValueError
        If there is no network or the networks' input widths differ.
    """
    return to_onnx_model(TanhNetworkStack(tuple(networks)), graph_name)
