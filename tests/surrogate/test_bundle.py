"""The data-only bundle of ``simcore train``: exact round trip, same artifact, clear errors."""

import json
import pickle
from pathlib import Path

import numpy as np
import pytest

from simcore.cli import main
from simcore.montecarlo.schema import PARAMETER_COLUMNS
from simcore.surrogate.artifact import write_artifact
from simcore.surrogate.bundle import BUNDLE_FORMAT, METADATA, load_bundle, save_bundle
from simcore.surrogate.gate import check
from simcore.surrogate.training import TrainedSurrogate, train_surrogate

DATA = Path(__file__).resolve().parents[2] / "models" / "paper-23m" / "datasets"
#: Small networks, few epochs (under a second): the test is about the state, not the fit.
SMALL = {"hidden": 3, "index_hidden": 2, "variance_hidden": 1, "max_epochs": 30}


@pytest.fixture(scope="module")
def trained() -> TrainedSurrogate:
    """A car31 dataset: bridge responses and vehicle indices (all reference kinds)."""
    return train_surrogate(DATA / "table3-n100-seed101.csv", hyperparameters=SMALL, seed=0)


@pytest.fixture(scope="module")
def bundle(trained, tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("bundle") / "bundle.npz"
    save_bundle(trained, path)
    return path


def test_a_loaded_bundle_predicts_to_the_last_bit(trained, bundle) -> None:
    loaded = load_bundle(bundle)
    lows, highs = np.array(trained.feature_ranges()).T
    # Beyond the ranges too, where the networks' clip bounds act.
    x = np.random.default_rng(0).uniform(0.7 * lows, 1.3 * highs, size=(500, len(lows)))
    np.testing.assert_array_equal(loaded.predict(x), trained.predict(x))
    got, want = loaded.estimator.predict_distribution(x), trained.estimator.predict_distribution(x)
    for name in ("log_location", "log_scale_passage", "log_scale"):
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)
    for name in ("features", "outputs", "metrics", "dataset", "hyperparameters", "bridge",
                 "irregularity", "units", "envelope", "data_ranges"):
        assert getattr(loaded, name) == getattr(trained, name), name
    assert loaded.estimator.get_params() == trained.estimator.get_params()
    assert loaded.estimator.physics_ == trained.estimator.physics_


def test_a_loaded_bundle_exports_and_gates_the_same(trained, bundle, tmp_path) -> None:
    loaded = load_bundle(bundle)
    memory = write_artifact(trained, tmp_path / "memory", "b", "1")
    disk = write_artifact(loaded, tmp_path / "disk", "b", "1")
    onnx_bytes = (disk / "model.onnx").read_bytes()
    assert onnx_bytes == (memory / "model.onnx").read_bytes(), "the same ONNX graph, bit for bit"
    cards = [json.loads((d / "card.json").read_text()) for d in (memory, disk)]
    for card in cards:
        card.pop("created_at")
    assert cards[0] == cards[1]
    fresh = DATA / "envelope-n300-seed102.csv"
    assert check(loaded, fresh).metrics == check(trained, fresh).metrics


def test_the_bundle_is_plain_arrays_and_json(bundle) -> None:
    with np.load(bundle, allow_pickle=False) as archive:
        metadata = json.loads(str(archive[METADATA][()]))
        dtypes = {archive[name].dtype for name in archive.files if name != METADATA}
    assert metadata["bundle_format"] == BUNDLE_FORMAT
    assert metadata["dataset"]["file"].endswith("table3-n100-seed101.csv")
    assert metadata["hyperparameters"]["hidden"] == 3 and "skill" in metadata["metrics"][
        "max_midspan_displacement_m"]
    assert dtypes == {np.dtype(np.float64)}


def _entries(path: Path) -> tuple[dict[str, np.ndarray], dict]:
    with np.load(path, allow_pickle=False) as archive:
        entries = {name: archive[name] for name in archive.files}
    return entries, json.loads(str(entries[METADATA][()]))


@pytest.mark.parametrize(
    ("tamper", "message"),
    [
        (lambda e, m: e.pop("estimator/models/1/mean/w1"),
         "lacks the array 'estimator/models/1/mean/w1'"),
        (lambda e, m: m.pop("bundle_format"), "no bundle_format"),
        (lambda e, m: m.update(bundle_format=BUNDLE_FORMAT + 1), "unknown bundle_format 2"),
        (lambda e, m: m.pop("metrics"), "lacks the entry 'metrics'"),
        (lambda e, m: m["estimator"]["models"].pop(), "outputs, 5 output models"),
        (lambda e, m: m["estimator"]["models"][0].update(kind="cubic"), "reference kind 'cubic'"),
        (lambda e, m: e.pop(METADATA), "not a surrogate bundle"),
        (lambda e, m: e.update({"estimator/surrogate_log_std": np.array([{}], dtype=object)}),
         "not plain data"),
    ],
)
def test_a_tampered_bundle_is_a_clear_error(bundle, tmp_path, tamper, message) -> None:
    entries, metadata = _entries(bundle)
    tamper(entries, metadata)
    if METADATA in entries:
        entries[METADATA] = np.array(json.dumps(metadata))
    path = tmp_path / "tampered.npz"
    np.savez(path, **entries)
    with pytest.raises(ValueError, match=message) as caught:
        load_bundle(path)
    assert str(path) in str(caught.value), "the message names the file"


def test_a_foreign_file_is_a_clear_error(trained, tmp_path) -> None:
    """The pickled bundle of older versions, an empty file, a CSV, a single array."""
    files = {"old.pkl": pickle.dumps(trained), "empty.npz": b"", "data.csv": b"a,b\n1,2\n"}
    for name, content in files.items():
        (tmp_path / name).write_bytes(content)
    np.save(tmp_path / "one.npy", np.zeros(3))
    for name in (*files, "one.npy"):
        with pytest.raises(ValueError, match="is not a surrogate bundle") as caught:
            load_bundle(tmp_path / name)
        assert str(tmp_path / name) in str(caught.value)
    with pytest.raises(ValueError, match="cannot read bundle"):
        load_bundle(tmp_path / "missing.npz")


def test_cli_worst_points_reads_the_bundle_and_export_rejects_a_pickle(
    trained, bundle, tmp_path, capsys
) -> None:
    out = tmp_path / "points.json"
    status = main(["worst-points", str(bundle), "--dataset",
                   str(DATA / "envelope-n300-seed102.csv"), "--n", "3", "--out", str(out)])
    assert status == 0, capsys.readouterr().err
    points = json.loads(out.read_text())
    assert len(points) == 3 and list(points[0]) == list(PARAMETER_COLUMNS)
    old = tmp_path / "old.pkl"
    old.write_bytes(pickle.dumps(trained))
    capsys.readouterr()
    status = main(["export", str(old), "--bridge-id", "b", "--version", "1",
                   "--models-dir", str(tmp_path / "models")])
    err = capsys.readouterr().err
    assert status == 2 and err.count("\n") == 1, err
    assert str(old) in err and "not a surrogate bundle" in err, err
    assert not (tmp_path / "models" / "b" / "1").exists()
