"""Surrogate loading: card v2 validation (JSON Schema), sha256, graph signature, predictions."""

from __future__ import annotations

import hashlib
import json
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import onnx
import pytest

from app.errors import InvalidModel
from app.surrogate import Surrogate, read_card
from tests.app.modelfactory import OUTPUTS


@pytest.fixture
def model_dir(models_dir: Path, tmp_path: Path) -> Path:
    """A private copy of the fixture model to break."""
    target = tmp_path / "copy" / "paper-23m" / "1"
    shutil.copytree(models_dir / "paper-23m" / "1", target)
    return target


def _edit(path: Path, change: Callable[[dict[str, Any]], None]) -> None:
    card = json.loads((path / "card.json").read_text())
    change(card)
    (path / "card.json").write_text(json.dumps(card))


def test_card_and_graph_are_read(models_dir: Path) -> None:
    model = Surrogate(models_dir / "paper-23m" / "1")
    assert model.outputs == tuple(name for name, _, _, _ in OUTPUTS)
    assert [f.name for f in model.features] == ["elastic_modulus_pa", "damping_ratio",
                                                "carbody_mass_kg", "speed_kmh"]
    assert model.card.gate_passed is True
    assert model.card.onnx.outputs.in_order() == ("responses", "log_location",
                                                  "log_scale_passage", "log_scale")
    pred = model.predict(np.array([[3.45e10, 0.02, 44000.0, 300.0]] * 3))
    for arr in (pred.expected, pred.log_location, pred.log_scale_passage, pred.log_scale):
        assert arr.shape == (3, 6)
    assert np.all(pred.log_scale >= pred.log_scale_passage), "sigma includes sigma_a"
    sigma_e = np.array([o.surrogate_log_std for o in model.card.outputs])
    np.testing.assert_allclose(pred.log_scale**2, pred.log_scale_passage**2 + sigma_e**2,
                               rtol=1e-9, err_msg="sigma^2 = sigma_a^2 + sigma_e^2")
    np.testing.assert_allclose(pred.expected,
                               np.exp(pred.log_location + 0.5 * pred.log_scale_passage**2),
                               rtol=1e-9, err_msg="expected = exp(mu + sigma_a^2 / 2)")


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda c: c["features"][0].__setitem__("min", "abc"),
         "features.0.min: 'abc' is not of type 'number'"),
        (lambda c: c["outputs"][1].__setitem__("name", None),
         "outputs.1.name: None is not one of"),
        (lambda c: c["features"][2].__setitem__("name", ["carbody_mass_kg"]),
         "features.2.name: ['carbody_mass_kg'] is not one of"),
        (lambda c: c.__setitem__("schema_version", 1),
         "card schema_version 1; this service reads version 2"),
        (lambda c: c.pop("gate"), "card: 'gate' is a required property"),
        (lambda c: c["features"][3].__setitem__("max", 100.0),
         "features: 'speed_kmh' needs min < max, got 200.0 >= 100.0"),
        (lambda c: c["outputs"].append(c["outputs"][0]), "outputs: names repeat"),
        (lambda c: c["onnx"].__setitem__("sha256", "f" * 64), "differs from the card's"),
    ],
    ids=["min-abc", "null-name", "list-name", "v1", "no-gate", "min-max", "repeat", "sha256"],
)
def test_malformed_card_is_refused(
    model_dir: Path, change: Callable[[dict[str, Any]], None], message: str
) -> None:
    _edit(model_dir, change)
    with pytest.raises(InvalidModel) as info:
        Surrogate(model_dir)
    assert message in info.value.detail, info.value.detail
    assert info.value.detail.startswith(str(model_dir)), "the message names the file"


@pytest.mark.parametrize("text", ["NaN", "Infinity", "-Infinity", "1e999"])
def test_non_finite_json_numbers_are_refused(model_dir: Path, text: str) -> None:
    raw = (model_dir / "card.json").read_text()
    card = json.loads(raw)
    old = json.dumps(card["outputs"][0]["metrics"]["rmse"])
    (model_dir / "card.json").write_text(raw.replace(f'"rmse": {old}', f'"rmse": {text}', 1))
    assert text in (model_dir / "card.json").read_text()
    with pytest.raises(InvalidModel) as info:
        read_card(model_dir)
    assert "cannot read card" in info.value.detail


def test_graph_outputs_and_input_width_are_checked(model_dir: Path) -> None:
    _edit(model_dir, lambda c: c["onnx"]["outputs"].__setitem__("log_scale", "sigma"))
    with pytest.raises(InvalidModel) as info:
        Surrogate(model_dir)
    assert "graph lacks outputs ['sigma']" in info.value.detail
    _edit(model_dir, lambda c: c["onnx"]["outputs"].__setitem__("log_scale", "log_scale"))
    _edit(model_dir, lambda c: c.__setitem__("features", c["features"][:3]))
    with pytest.raises(InvalidModel) as info:
        Surrogate(model_dir)
    assert "does not take 3 card features per row" in info.value.detail


def test_output_width_is_checked_at_warm_up(model_dir: Path) -> None:
    """A card naming fewer outputs than the graph returns is refused at warm-up."""
    _edit(model_dir, lambda c: c.__setitem__("outputs", c["outputs"][:5]))
    with pytest.raises(InvalidModel) as info:
        Surrogate(model_dir)
    assert "has shape (1, 6), expected (1, 5)" in info.value.detail


def test_graph_with_float_input_is_refused(model_dir: Path) -> None:
    proto = onnx.load(model_dir / "model.onnx")
    proto.graph.input[0].type.tensor_type.elem_type = onnx.TensorProto.FLOAT
    data = proto.SerializeToString()
    (model_dir / "model.onnx").write_bytes(data)
    _edit(model_dir, lambda c: c["onnx"].__setitem__("sha256",
                                                     hashlib.sha256(data).hexdigest()))
    with pytest.raises(InvalidModel) as info:
        Surrogate(model_dir)
    assert "tensor(double)" in info.value.detail or "cannot load" in info.value.detail


@pytest.mark.parametrize("root", ["fixture", "shipped"])
def test_bulk_predictions_are_the_float64_ones_in_single_precision(
    models_dir: Path, root: str
) -> None:
    """The float32 bulk graph against the float64 graph on 200 000 random rows of the box
    (more than one chunk, so the threaded path runs): within 1e-4 on the log scale."""
    from app.surrogate import BULK_CHUNK_ROWS, BULK_TOLERANCE
    from tests.app.conftest import SHIPPED_MODELS

    model = Surrogate((models_dir if root == "fixture" else SHIPPED_MODELS) / "paper-23m" / "1")
    rng = np.random.default_rng(0)
    low = np.array([f.min for f in model.features])
    high = np.array([f.max for f in model.features])
    x = low + (high - low) * rng.random((200_000, len(low)))
    assert len(x) > 3 * BULK_CHUNK_ROWS
    exact = model.predict(x)
    bulk = model.predict_bulk(x, ["expected", "log_location", "log_scale_passage", "log_scale"])
    assert model._bulk is not None, "the float32 graph passed its check"
    for name in ("log_location", "log_scale_passage", "log_scale"):
        assert bulk[name].dtype == np.float64 and bulk[name].shape == exact.expected.shape
        assert np.max(np.abs(bulk[name] - getattr(exact, name))) <= BULK_TOLERANCE, name
    assert np.max(np.abs(bulk["expected"] / exact.expected - 1)) <= BULK_TOLERANCE
    only = model.predict_bulk(x[:10], ["log_scale"])
    assert set(only) == {"log_scale"} and only["log_scale"].shape == (10, len(model.outputs))
