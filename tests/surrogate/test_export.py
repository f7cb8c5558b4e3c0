"""ONNX export and the model card follow docs/model_artifact.md."""

import hashlib
import json

import numpy as np
import onnx
import onnxruntime as ort
import pytest

from simcore.montecarlo.schema import DEFAULT_FEATURES
from simcore.surrogate.artifact import ArtifactExistsError, write_artifact
from simcore.surrogate.card import ModelCard
from simcore.surrogate.network import TanhNetwork
from simcore.surrogate.onnx_export import build_onnx_model
from simcore.surrogate.scaling import MinMaxScaling
from simcore.surrogate.training import train_surrogate

CARD_KEYS = {
    "schema_version",
    "bridge_id",
    "version",
    "created_at",
    "simcore_version",
    "description",
    "features",
    "outputs",
    "onnx",
    "dataset",
    "trainer",
    "bridge",
    "irregularity",
    "physics",
    "gate",
}


@pytest.fixture(scope="module")
def trained(small_dataset):
    return train_surrogate(small_dataset, hyperparameters={"max_epochs": 200}, seed=0)


def test_only_outputs_present_are_trained(trained) -> None:
    assert trained.outputs == ["max_midspan_displacement_m", "max_deck_acceleration_m_s2"], (
        "moving-force data have no vehicle indices, so only the bridge outputs are trained"
    )
    assert trained.features == list(DEFAULT_FEATURES), "default features: E, damping, mass, v"


def test_onnx_matches_estimator(trained, tmp_path) -> None:
    model_dir = write_artifact(trained, tmp_path, "test-bridge", "1")
    session = ort.InferenceSession(str(model_dir / "model.onnx"))
    rng = np.random.default_rng(0)
    lows, highs = np.array(trained.feature_ranges()).T
    x = rng.uniform(lows, highs, size=(257, len(lows)))
    got = session.run(["responses"], {"features": x})[0]
    np.testing.assert_allclose(
        got, trained.predict(x), rtol=1e-9, atol=0, err_msg="ONNX must equal the estimator"
    )
    assert got.dtype == np.float64 and got.shape == (257, 2), "float64 [N, n_outputs]"
    one = session.run(["responses"], {"features": x[:1]})[0]
    assert one.shape == (1, 2), "dynamic batch: a single row works too"
    model = onnx.load(model_dir / "model.onnx")
    assert model.opset_import[0].version >= 17, "opset >= 17"
    assert [o.name for o in model.graph.output] == [
        "responses", "log_location", "log_scale_passage", "log_scale"
    ], "expected value and the lognormal's parameters"
    assert {node.op_type for node in model.graph.node} >= {"Log", "Gemm", "Tanh", "Exp"}, (
        "physics inputs, power law and networks are inside the graph"
    )


def test_card_follows_the_contract(trained, tmp_path, small_dataset) -> None:
    model_dir = write_artifact(trained, tmp_path, "test-bridge", "7", description="test")
    assert sorted(p.name for p in model_dir.iterdir()) == ["card.json", "model.onnx"], (
        "a version directory holds exactly model.onnx and card.json"
    )
    text = (model_dir / "card.json").read_text()
    card = json.loads(text)
    assert set(card) == CARD_KEYS, f"card keys {set(card) ^ CARD_KEYS}"
    assert ModelCard.model_validate_json(text).to_json() == text, "the card round-trips exactly"
    sha = hashlib.sha256((model_dir / "model.onnx").read_bytes()).hexdigest()
    assert card["onnx"]["sha256"] == sha, "card sha256 is that of model.onnx"
    assert card["onnx"]["input_name"] == "features"
    assert card["onnx"]["outputs"]["expected"] == "responses"
    assert [f["name"] for f in card["features"]] == list(DEFAULT_FEATURES), "feature order"
    speed = card["features"][3]
    assert speed["unit"] == "km/h", "unit"
    assert (speed["min"], speed["max"]) == (200.0, 380.0), (
        "an envelope plan's card states the envelope as the validity range (default 200-380 km/h)"
    )
    for output in card["outputs"]:
        metrics = output["metrics"]
        assert metrics["n"] == 12, "20 % of the 60 samples are held out"
        assert metrics["skill"] > 0.8, f"{output['name']} is learnt from 48 samples: {metrics}"
        assert output["surrogate_log_std"] >= 0, "the surrogate's own error is recorded"
    assert [o["reference"] for o in card["outputs"]] == [
        "static_deflection", "static_acceleration"
    ], "each output's closed-form normalisation is recorded"
    assert card["gate"] is None, "no gate was run for this export"
    displacement = card["outputs"][0]["metrics"]
    assert displacement["mean_abs_rel_error"] < 0.05, f"displacement: {displacement}"
    expected_sha = hashlib.sha256(small_dataset.read_bytes()).hexdigest()
    assert card["dataset"]["sha256"] == expected_sha, "dataset sha256 recorded"
    assert card["dataset"]["plan"] == "envelope" and card["dataset"]["n_samples"] == 60
    assert card["trainer"]["name"] == "predictive_lognormal"
    assert card["trainer"]["hyperparameters"]["hidden"] == 10, "hyper-parameters recorded"
    assert card["bridge"]["span_m"] == 23.1, "bridge config recorded"


def test_existing_version_is_never_touched(trained, tmp_path) -> None:
    model_dir = write_artifact(trained, tmp_path, "test-bridge", "1")
    before = (model_dir / "card.json").read_bytes()
    with pytest.raises(ArtifactExistsError):
        write_artifact(trained, tmp_path, "test-bridge", "1")
    assert (model_dir / "card.json").read_bytes() == before, "existing version unchanged"
    leftovers = [p.name for p in (tmp_path / "test-bridge").iterdir() if p.name.startswith(".")]
    assert leftovers == [], f"no staging directories left behind: {leftovers}"
    with pytest.raises(ValueError, match="plain directory name"):
        write_artifact(trained, tmp_path, "test-bridge", "../escape")


def _network(n_inputs: int, offset: float) -> TanhNetwork:
    """A 2-hidden-neuron network with its own input and target scaling."""
    x_scaling = MinMaxScaling(np.full(n_inputs, offset), np.full(n_inputs, offset + 2.0))
    y_scaling = MinMaxScaling(np.array([offset]), np.array([3.0 * offset + 1.0]))
    w1 = np.linspace(-1.0, 1.0, 2 * n_inputs).reshape(2, n_inputs)
    return TanhNetwork(x_scaling, y_scaling, w1, np.array([0.1, -0.2]), np.array([0.7, -0.4]), 0.05)


def test_networks_with_their_own_scalings_share_one_graph() -> None:
    networks = [_network(3, 1.0), _network(3, 5.0)]
    model = build_onnx_model(networks, graph_name="pair")
    assert model.graph.name == "pair", "graph name stored"
    session = ort.InferenceSession(model.SerializeToString())
    x = np.random.default_rng(1).uniform(0.0, 8.0, size=(50, 3))
    got = session.run(["responses"], {"features": x})[0]
    expected = np.column_stack([net.predict(x) for net in networks])
    np.testing.assert_allclose(got, expected, rtol=1e-9, atol=0, err_msg="column = its network")


def test_build_onnx_model_refuses_inconsistent_networks() -> None:
    with pytest.raises(ValueError, match="at least one network"):
        build_onnx_model([])
    with pytest.raises(ValueError, match="same number of inputs"):
        build_onnx_model([_network(3, 1.0), _network(4, 1.0)])
