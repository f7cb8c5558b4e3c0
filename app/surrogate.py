"""Loading and running one surrogate artifact (``model.onnx`` + ``card.json``).

The contract is ``docs/model_artifact.md``. The card (schema version 2) is validated against
``app/model_card.schema.json``, the JSON Schema of simcore's ``ModelCard`` (app never imports
simcore), then turned into the frozen dataclasses below. The ONNX file's sha256 must equal
``card.onnx.sha256``; the graph takes raw SI ``features`` ``[N, n_features]`` and returns four
float64 ``[N, k]`` tensors in card output order:

- ``expected``: the expected response over track-irregularity samples;
- ``log_location`` :math:`\\mu` and ``log_scale`` :math:`\\sigma`: one passage's response is
  lognormal, :math:`\\ln y \\sim N(\\mu, \\sigma^2)`, with
  :math:`\\sigma = \\sqrt{\\sigma_a^2 + \\sigma_e^2}` including the surrogate's own error;
- ``log_scale_passage`` :math:`\\sigma_a`: the irregularity scatter of one passage alone.

Sampling-heavy queries (exceedance, reliability, sensitivity) run :meth:`Surrogate.predict_bulk`:
the same graph in single precision (initializers and tensor types converted at load time,
2-3x faster in onnxruntime, whose float64 ``Tanh`` is scalar), only the outputs asked for, in
chunks over a few threads. Built at the first bulk query, it must agree with the float64 graph
within :data:`BULK_TOLERANCE` on the log scale over the validated box, else bulk queries use
float64.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import logging
import math
import os
import threading
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import onnx
import onnxruntime as ort
from jsonschema import Draft202012Validator
from jsonschema.exceptions import best_match

from app.errors import InvalidModel

#: The card schema version this service reads.
CARD_SCHEMA_VERSION = 2
#: JSON Schema of the card, generated from ``simcore.surrogate.card.ModelCard``.
CARD_SCHEMA_FILE = Path(__file__).with_name("model_card.schema.json")
#: Longest error message taken over from jsonschema (it quotes the offending value).
_MAX_MESSAGE = 300
#: Largest difference (log scale, 1) allowed between the float32 bulk graph and the model.
BULK_TOLERANCE = 1e-4
#: Rows per onnxruntime run of a bulk prediction, and the threads running them.
BULK_CHUNK_ROWS = 32_768
BULK_THREADS = min(4, os.cpu_count() or 1)
_BULK_POOL = ThreadPoolExecutor(max_workers=BULK_THREADS, thread_name_prefix="bulk-onnx")

logger = logging.getLogger(__name__)


@dataclass(frozen=True)
class FeatureSpec:
    """One surrogate input: name, unit and validated range (raw SI units)."""

    name: str
    unit: str
    min: float
    max: float


@dataclass(frozen=True)
class HeldOutMetrics:
    """Accuracy of one output on held-out data.

    ``skill`` is :math:`R^2` of the expected value against single passages (0: no better
    than the constant mean); ``coverage_90`` the share of observations inside the predicted
    90 % interval of one passage.
    """

    n: int
    mean_abs_rel_error: float
    max_abs_rel_error: float
    rmse: float
    skill: float
    coverage_90: float


@dataclass(frozen=True)
class OutputSpec:
    """One output: unit, normalisation, surrogate error :math:`\\sigma_e` and metrics."""

    name: str
    unit: str
    reference: str
    #: :math:`\sigma_e`, the surrogate's own error on the log scale (1).
    surrogate_log_std: float
    metrics: HeldOutMetrics


@dataclass(frozen=True)
class OnnxOutputNames:
    """Names of the graph's four ``[N, k]`` outputs."""

    expected: str
    log_location: str
    log_scale_passage: str
    log_scale: str

    def in_order(self) -> tuple[str, str, str, str]:
        """``(expected, log_location, log_scale_passage, log_scale)``."""
        return (self.expected, self.log_location, self.log_scale_passage, self.log_scale)


@dataclass(frozen=True)
class OnnxSpec:
    """The graph file and its signature."""

    file: str
    sha256: str
    input_name: str
    outputs: OnnxOutputNames
    opset: int


@dataclass(frozen=True)
class DatasetSpec:
    """A dataset the model was trained or checked on."""

    file: str
    sha256: str
    n_samples: int
    plan: str | None
    seed: int | None


@dataclass(frozen=True)
class TrainerSpec:
    """Trainer name and hyper-parameters."""

    name: str
    hyperparameters: dict[str, Any]


@dataclass(frozen=True)
class Gate:
    """The activation gate's verdict on a fresh validation campaign (card ``gate``)."""

    passed: bool
    checked_at: str
    validation: DatasetSpec
    thresholds: dict[str, float]
    metrics: dict[str, HeldOutMetrics]
    active_model: str | None
    active_metrics: dict[str, HeldOutMetrics] | None
    reasons: tuple[str, ...]


@dataclass(frozen=True)
class Card:
    """A validated ``card.json`` (schema version 2); ``data`` is the JSON as read."""

    schema_version: int
    bridge_id: str
    version: str
    created_at: str
    simcore_version: str
    description: str
    features: tuple[FeatureSpec, ...]
    outputs: tuple[OutputSpec, ...]
    physics: dict[str, float]
    onnx: OnnxSpec
    dataset: DatasetSpec
    trainer: TrainerSpec
    bridge: dict[str, Any]
    irregularity: dict[str, Any]
    gate: Gate | None
    data: dict[str, Any] = field(compare=False, repr=False)

    @property
    def gate_passed(self) -> bool:
        """Whether the card records a passed activation gate."""
        return self.gate is not None and self.gate.passed

    def output(self, name: str) -> OutputSpec:
        """The card entry of output ``name`` (``KeyError`` if the model lacks it)."""
        for out in self.outputs:
            if out.name == name:
                return out
        raise KeyError(name)


@lru_cache(maxsize=1)
def _validator() -> Draft202012Validator:
    schema = json.loads(CARD_SCHEMA_FILE.read_text(encoding="utf-8"))
    Draft202012Validator.check_schema(schema)
    return Draft202012Validator(schema)


def _reject_constant(name: str) -> float:
    raise ValueError(f"{name} is not valid JSON")


def _finite_float(text: str) -> float:
    value = float(text)
    if not math.isfinite(value):
        raise ValueError(f"number {text} is not finite")
    return value


def loads_strict(text: str) -> Any:
    """``json.loads`` refusing ``NaN``, ``Infinity`` and numbers that overflow to infinity."""
    return json.loads(text, parse_constant=_reject_constant, parse_float=_finite_float)


def _metrics(data: dict[str, Any]) -> HeldOutMetrics:
    return HeldOutMetrics(
        n=int(data["n"]),
        mean_abs_rel_error=float(data["mean_abs_rel_error"]),
        max_abs_rel_error=float(data["max_abs_rel_error"]),
        rmse=float(data["rmse"]),
        skill=float(data["skill"]),
        coverage_90=float(data["coverage_90"]),
    )


def _dataset(data: dict[str, Any]) -> DatasetSpec:
    return DatasetSpec(
        file=str(data["file"]), sha256=str(data["sha256"]), n_samples=int(data["n_samples"]),
        plan=data["plan"], seed=data["seed"],
    )


def _gate(data: dict[str, Any] | None) -> Gate | None:
    if data is None:
        return None
    active = data["active_metrics"]
    return Gate(
        passed=bool(data["passed"]),
        checked_at=str(data["checked_at"]),
        validation=_dataset(data["validation"]),
        thresholds={k: v for k, v in data["thresholds"].items()},
        metrics={k: _metrics(v) for k, v in data["metrics"].items()},
        active_model=data["active_model"],
        active_metrics=None if active is None else {k: _metrics(v) for k, v in active.items()},
        reasons=tuple(str(r) for r in data["reasons"]),
    )


def _check_semantics(data: dict[str, Any]) -> None:
    """What the JSON Schema cannot say (simcore's model validators): ranges, unique names."""
    for feat in data["features"]:
        if not feat["min"] < feat["max"]:
            raise ValueError(
                f"features: {feat['name']!r} needs min < max, got {feat['min']} >= {feat['max']}"
            )
    for key in ("features", "outputs"):
        names = [item["name"] for item in data[key]]
        if len(set(names)) != len(names):
            raise ValueError(f"{key}: names repeat: {names}")


def parse_card(data: Any, where: str = "card.json") -> Card:
    """Validate card JSON ``data`` (already parsed) and build the :class:`Card`.

    Raises
    ------
    InvalidModel
        Not an object, another schema version, a schema violation, ``min >= max`` or a
        repeated name; the message names the offending key.
    """
    if not isinstance(data, dict):
        raise InvalidModel(f"{where}: card must be a JSON object")
    version = data.get("schema_version")
    if version != CARD_SCHEMA_VERSION or isinstance(version, bool):
        raise InvalidModel(
            f"{where}: card schema_version {version!r}; this service reads version "
            f"{CARD_SCHEMA_VERSION} (docs/model_artifact.md)"
        )
    error = best_match(_validator().iter_errors(data))
    if error is not None:
        key = ".".join(str(p) for p in error.absolute_path) or "card"
        message = error.message
        if len(message) > _MAX_MESSAGE:
            message = message[:_MAX_MESSAGE] + "..."
        raise InvalidModel(f"{where}: {key}: {message}")
    try:
        _check_semantics(data)
    except ValueError as exc:
        raise InvalidModel(f"{where}: {exc}") from None
    onnx_info = data["onnx"]
    return Card(
        schema_version=int(data["schema_version"]),
        bridge_id=str(data["bridge_id"]),
        version=str(data["version"]),
        created_at=str(data["created_at"]),
        simcore_version=str(data["simcore_version"]),
        description=str(data["description"]),
        features=tuple(
            FeatureSpec(str(f["name"]), str(f["unit"]), float(f["min"]), float(f["max"]))
            for f in data["features"]
        ),
        outputs=tuple(
            OutputSpec(
                name=str(o["name"]),
                unit=str(o["unit"]),
                reference=str(o["reference"]),
                surrogate_log_std=float(o["surrogate_log_std"]),
                metrics=_metrics(o["metrics"]),
            )
            for o in data["outputs"]
        ),
        physics={k: float(v) for k, v in data["physics"].items()},
        onnx=OnnxSpec(
            file=str(onnx_info["file"]),
            sha256=str(onnx_info["sha256"]),
            input_name=str(onnx_info["input_name"]),
            outputs=OnnxOutputNames(**{k: str(v) for k, v in onnx_info["outputs"].items()}),
            opset=int(onnx_info["opset"]),
        ),
        dataset=_dataset(data["dataset"]),
        trainer=TrainerSpec(str(data["trainer"]["name"]),
                            dict(data["trainer"]["hyperparameters"])),
        bridge=dict(data["bridge"]),
        irregularity=dict(data["irregularity"]),
        gate=_gate(data["gate"]),
        data=data,
    )


def file_sha256(path: Path) -> str:
    """Hex sha256 of a file's bytes."""
    digest = hashlib.sha256()
    with path.open("rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def read_card(model_dir: Path) -> Card:
    """Read and validate ``model_dir/card.json`` (not the ONNX file).

    Raises
    ------
    InvalidModel
        Unreadable, not strict JSON (``NaN``, ``Infinity``), or an invalid card.
    """
    path = model_dir / "card.json"
    try:
        data = loads_strict(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError) as exc:
        raise InvalidModel(f"{path}: cannot read card ({exc})") from exc
    return parse_card(data, str(path))


def single_precision(model_bytes: bytes) -> bytes:
    """The ONNX graph with every float64 initializer, tensor type and cast made float32."""
    model = onnx.load_from_string(model_bytes)
    double, single = onnx.TensorProto.DOUBLE, onnx.TensorProto.FLOAT
    for init in model.graph.initializer:
        if init.data_type == double:
            array = onnx.numpy_helper.to_array(init).astype(np.float32)
            init.CopyFrom(onnx.numpy_helper.from_array(array, init.name))
    graph = model.graph
    for info in itertools.chain(graph.input, graph.output, graph.value_info):
        if info.type.tensor_type.elem_type == double:
            info.type.tensor_type.elem_type = single
    for node in graph.node:
        for attr in node.attribute:
            if node.op_type == "Cast" and attr.name == "to" and attr.i == double:
                attr.i = single
    return model.SerializeToString()


@dataclass(frozen=True)
class Prediction:
    """The graph's four outputs, each ``(n, k)`` in card output order.

    One passage's response is lognormal: :math:`\\ln y \\sim N(\\mu, \\sigma^2)`.
    """

    #: Expected response over irregularity samples, output units.
    expected: np.ndarray
    #: :math:`\mu`, log of the output unit.
    log_location: np.ndarray
    #: :math:`\sigma_a`, irregularity scatter of one passage (1).
    log_scale_passage: np.ndarray
    #: :math:`\sigma = \sqrt{\sigma_a^2 + \sigma_e^2}` (1).
    log_scale: np.ndarray


class Surrogate:
    """A verified, warmed ONNX surrogate of one bridge.

    Parameters
    ----------
    model_dir
        ``models/<bridge_id>/<version>/``.
    threads
        onnxruntime intra-op threads.

    Raises
    ------
    InvalidModel
        Bad card, missing file, sha256 mismatch, or a graph whose signature or warm-up
        output does not match the card.
    """

    def __init__(self, model_dir: Path, threads: int = 1) -> None:
        self.model_dir = model_dir
        self.card = read_card(model_dir)
        self.bridge_id = self.card.bridge_id
        self.version = self.card.version
        onnx_path = model_dir / self.card.onnx.file
        if not onnx_path.is_file():
            raise InvalidModel(f"{onnx_path}: ONNX file missing")
        data = onnx_path.read_bytes()
        self.sha256 = hashlib.sha256(data).hexdigest()
        if self.sha256 != self.card.onnx.sha256.lower():
            raise InvalidModel(
                f"{onnx_path}: sha256 {self.sha256} differs from the card's {self.card.onnx.sha256}"
            )
        self.features = self.card.features
        self.outputs = tuple(o.name for o in self.card.outputs)
        self._input = self.card.onnx.input_name
        self._outputs = list(self.card.onnx.outputs.in_order())
        opts = ort.SessionOptions()
        opts.intra_op_num_threads = threads
        opts.inter_op_num_threads = 1
        opts.enable_cpu_mem_arena = False  # return exceedance buffers instead of keeping them
        try:
            self._session = ort.InferenceSession(
                data, sess_options=opts, providers=["CPUExecutionProvider"]
            )
        except Exception as exc:  # onnxruntime raises its own exception types
            raise InvalidModel(f"{onnx_path}: onnxruntime cannot load it ({exc})") from exc
        self._check_signature(onnx_path)
        self.warm()
        self._graph, self._options = data, opts
        self._bulk_lock = threading.Lock()
        self._bulk_checked = False
        self._bulk: ort.InferenceSession | None = None

    @property
    def model_id(self) -> str:
        """``<bridge_id>/<version>``."""
        return f"{self.bridge_id}/{self.version}"

    def _check_signature(self, onnx_path: Path) -> None:
        inputs = {i.name: i for i in self._session.get_inputs()}
        outputs = {o.name: o for o in self._session.get_outputs()}
        if self._input not in inputs:
            raise InvalidModel(f"{onnx_path}: graph lacks input {self._input!r}")
        missing = [name for name in self._outputs if name not in outputs]
        if missing:
            raise InvalidModel(
                f"{onnx_path}: graph lacks outputs {missing}; it has {sorted(outputs)}"
            )
        node = inputs[self._input]
        if node.type != "tensor(double)":
            raise InvalidModel(f"{onnx_path}: input must be tensor(double), not {node.type}")
        bad = [n for n in self._outputs if outputs[n].type != "tensor(double)"]
        if bad:
            raise InvalidModel(f"{onnx_path}: outputs {bad} must be tensor(double)")
        shape = node.shape
        if len(shape) != 2 or (isinstance(shape[1], int) and shape[1] != len(self.features)):
            raise InvalidModel(
                f"{onnx_path}: input shape {shape} does not take {len(self.features)} card "
                "features per row"
            )

    def warm(self) -> None:
        """Run one inference at the centre of the validated box; checks the output shapes.

        Raises
        ------
        InvalidModel
            An output is not ``(1, len(outputs))``, not finite, or a scale is negative.
        """
        centre = np.array([[0.5 * (f.min + f.max) for f in self.features]], dtype=np.float64)
        try:
            pred = self.predict(centre)
        except InvalidModel:
            raise
        except Exception as exc:  # onnxruntime raises its own exception types
            raise InvalidModel(f"{self.model_dir}: warm-up inference failed ({exc})") from exc
        want = (1, len(self.outputs))
        for name, arr in zip(self._outputs, _fields(pred), strict=True):
            if arr.shape != want or not np.all(np.isfinite(arr)):
                raise InvalidModel(
                    f"{self.model_dir}: warm-up output {name!r} has shape {arr.shape}, "
                    f"expected {want} finite values"
                )
        if np.any(pred.log_scale < 0) or np.any(pred.log_scale_passage < 0):
            raise InvalidModel(f"{self.model_dir}: warm-up gave a negative log scale")
        if np.any(pred.expected <= 0):
            raise InvalidModel(f"{self.model_dir}: warm-up gave a non-positive expected value")

    def _single_precision_session(
        self, data: bytes, opts: ort.SessionOptions
    ) -> ort.InferenceSession | None:
        """The float32 session if it matches the model over the box's corners and centre."""
        try:
            session = ort.InferenceSession(single_precision(data), sess_options=opts,
                                           providers=["CPUExecutionProvider"])
        except Exception as exc:  # onnxruntime raises its own exception types
            logger.warning("%s: no float32 bulk graph (%s); bulk queries use float64",
                           self.model_dir, exc)
            return None
        corners = np.array(list(itertools.product(*((f.min, f.max) for f in self.features))))
        probe = np.vstack([corners, 0.5 * (corners.min(axis=0) + corners.max(axis=0))])
        exact = self.predict(probe)
        names = [self.card.onnx.outputs.log_location, self.card.onnx.outputs.log_scale]
        fast = session.run(names, {self._input: probe.astype(np.float32)})
        worst = max(float(np.max(np.abs(exact.log_location - fast[0]))),
                    float(np.max(np.abs(exact.log_scale - fast[1]))))
        if not worst <= BULK_TOLERANCE:
            logger.warning("%s: float32 graph differs by %.2e on the log scale; bulk queries "
                           "use float64", self.model_dir, worst)
            return None
        return session

    def predict_bulk(self, x: np.ndarray, fields: Sequence[str]) -> dict[str, np.ndarray]:
        """Graph outputs ``fields`` (of ``expected, log_location, log_scale_passage,
        log_scale``) for many rows, float32 inside, float64 ``(n, k)`` out.

        Rows run in chunks of :data:`BULK_CHUNK_ROWS` on :data:`BULK_THREADS` threads.
        """
        names = [getattr(self.card.onnx.outputs, f) for f in fields]
        with self._bulk_lock:  # built and checked at the first bulk query, not at load
            if not self._bulk_checked:
                self._bulk = self._single_precision_session(self._graph, self._options)
                self._bulk_checked = True
        session, dtype = ((self._bulk, np.float32) if self._bulk is not None
                          else (self._session, np.float64))
        feed = np.ascontiguousarray(x, dtype=dtype)
        n = feed.shape[0]

        def run(rows: slice) -> list[np.ndarray]:
            return [np.asarray(r) for r in session.run(names, {self._input: feed[rows]})]

        chunks = [slice(s, min(n, s + BULK_CHUNK_ROWS))
                  for s in range(0, n, BULK_CHUNK_ROWS)] or [slice(0, 0)]
        parts = list(_BULK_POOL.map(run, chunks)) if len(chunks) > 1 else [run(chunks[0])]
        out = {}
        for j, field_name in enumerate(fields):
            array = np.concatenate([p[j] for p in parts]).astype(np.float64, copy=False)
            if array.shape != (n, len(self.outputs)):
                raise InvalidModel(f"{self.model_dir}: output {names[j]!r} has shape "
                                   f"{array.shape}, expected ({n}, {len(self.outputs)})")
            out[field_name] = array
        return out

    def predict(self, x: np.ndarray) -> Prediction:
        """The four graph outputs for raw features ``x`` of shape ``(n, n_features)``."""
        feed = {self._input: np.ascontiguousarray(x, dtype=np.float64)}
        result = self._session.run(self._outputs, feed)
        n = x.shape[0]
        arrays = [np.asarray(r, dtype=np.float64) for r in result]
        for name, arr in zip(self._outputs, arrays, strict=True):
            if arr.ndim != 2 or arr.shape[0] != n or arr.shape[1] != len(self.outputs):
                raise InvalidModel(
                    f"{self.model_dir}: output {name!r} has shape {arr.shape}, expected "
                    f"({n}, {len(self.outputs)})"
                )
        return Prediction(*arrays)


def _fields(pred: Prediction) -> tuple[np.ndarray, ...]:
    return (pred.expected, pred.log_location, pred.log_scale_passage, pred.log_scale)
