"""The service's retrain entry point and the train/export CLI."""

import json

import pytest

from simcore import retrain
from simcore.cli import main
from simcore.surrogate.gate import DEFAULT_THRESHOLDS, GateRejected
from tests.surrogate.conftest import CHEAP_BASE


def test_retrain_exports_a_gated_version_and_refuses_a_worse_one(tmp_path) -> None:
    """One retrain exports a version with a passed gate; a stricter gate on the same
    campaigns rejects the candidate and writes nothing (one test: the second retrain resumes
    the first one's campaigns instead of simulating 140 passages again)."""
    seen: list[float] = []
    target = retrain.retrain(
        "b1", {"span_m": 20.0}, "table3", 100, 4, tmp_path, "2",
        progress=lambda f, m: seen.append(f), workers=1, base_config=CHEAP_BASE,
    )
    assert target == tmp_path / "b1" / "2" and (target / "model.onnx").is_file(), "exported"
    card = json.loads((target / "card.json").read_text())
    assert card["bridge"]["span_m"] == 20.0, "the requested bridge was simulated"
    assert card["dataset"]["plan"] == "table3" and card["version"] == "2"
    assert card["gate"]["passed"] and card["gate"]["reasons"] == [], card["gate"]
    assert card["gate"]["validation"]["n_samples"] == retrain.validation_size(100) == 40
    assert card["gate"]["validation"]["seed"] != card["dataset"]["seed"], "independent seeds"
    assert seen == sorted(seen) and seen[-1] == 1.0, "progress rises to 1"
    with pytest.raises(FileExistsError):
        retrain.retrain("b1", {}, "table3", 100, 4, tmp_path, "2", workers=1)
    with pytest.raises(ValueError, match="plan"):
        retrain.retrain("b1", {}, "grid", 100, 4, tmp_path, "3", workers=1)
    with pytest.raises(ValueError, match=f">= {retrain.MIN_RETRAIN_SAMPLES}"):
        retrain.retrain("b1", {}, "table3", 12, 4, tmp_path, "3", workers=1)

    # Same data (the kept campaigns are resumed, not simulated again), but a candidate whose
    # validation error must beat an impossible bar.
    strict = DEFAULT_THRESHOLDS.model_copy(update={"max_displacement_mean_abs_rel_error": 1e-9})
    with pytest.raises(GateRejected) as caught:
        retrain.retrain("b1", {"span_m": 20.0}, "table3", 100, 4, tmp_path, "5", workers=1,
                         base_config=CHEAP_BASE, thresholds=strict)
    result = caught.value.result
    assert not result.passed and "displacement error" in result.reasons[0], result.reasons
    assert "max_midspan_displacement_m" in result.metrics, "the rejected model's metrics"
    assert not (tmp_path / "b1" / "5").exists(), "a rejected model is never written"


def test_cli_train_then_export(tmp_path, small_dataset, capsys) -> None:
    """``simcore train`` then ``export`` through the CLI's ``main`` in this process (each
    ``python -m simcore`` would spend seconds importing; tests/cli runs the module itself)."""
    bundle = tmp_path / "bundle.npz"
    status = main(["train", str(small_dataset), "--out", str(bundle), "--hidden", "4"])
    out, err = capsys.readouterr()
    assert status == 0, err
    metrics = json.loads(out)["metrics"]
    assert metrics["max_midspan_displacement_m"]["skill"] > 0.7, f"learnt: {metrics}"
    export = ["export", str(bundle), "--bridge-id", "b", "--version", "1",
              "--models-dir", str(tmp_path / "models")]
    status = main(export)
    out, err = capsys.readouterr()
    assert status == 0, err
    assert json.loads(out)["model_dir"] == str(tmp_path / "models" / "b" / "1")
    assert main(export) == 2, "an existing version is a user error (exit 2)"
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "exists" in err, err


def test_retrain_plans_are_centred_on_the_inspection_state() -> None:
    inspected = {"elastic_modulus_pa": 2.8e10, "damping_ratio": 0.012}
    envelope = retrain.centred_plan("envelope", 10, 0, inspected).envelope
    low, high = envelope["elastic_modulus_pa"]
    assert low < 2.8e10 < high and abs((low + high) / 2 / 2.8e10 - 1) < 0.01, envelope
    assert envelope["damping_ratio"][0] < 0.012 < envelope["damping_ratio"][1]
    table3 = retrain.centred_plan("table3", 10, 0, inspected).distributions()
    assert table3["elastic_modulus_pa"] == ("normal", 2.8e10, 2.76e9), "E ~ N(inspected, 2.76)"
    assert table3["damping_ratio"][1] == 0.012, "damping centred on the inspected value"
    assert retrain.centred_plan("table3", 10, 0, {}).distributions()["damping_ratio"][1] == 0.02
