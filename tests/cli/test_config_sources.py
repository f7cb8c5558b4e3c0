"""CONFIG as a file, inline JSON or stdin; ``defaults`` prints the full config (in-process)."""

import io
import json
import sys

import pytest

from simcore.cli import EXIT_BAD_INPUT, main
from simcore.config import PassageConfig


def run(capsys, *argv: str, stdin: str | None = None, monkeypatch=None) -> tuple[int, str, str]:
    if stdin is not None:
        monkeypatch.setattr(sys, "stdin", io.StringIO(stdin))
    status = main(list(argv))
    out, err = capsys.readouterr()
    return status, out, err


def test_defaults_prints_every_key_at_its_default(capsys):
    status, out, _ = run(capsys, "defaults")
    assert status == 0
    assert json.loads(out) == PassageConfig().model_dump(mode="json"), "the full default config"
    assert "axle_positions_m" not in json.loads(out)["train"], "a car31 train has no axle list"


def test_defaults_lists_the_keys_of_the_chosen_train_model(capsys):
    _, out, _ = run(capsys, "defaults", '{"train": {"model": "moving_force"}}')
    train = json.loads(out)["train"]
    assert train["axle_positions_m"] is None, "optional keys listed too (null)"
    assert "mass_kg" not in train, "the sprung mass's keys belong to its own model"
    _, out, _ = run(capsys, "defaults", '{"train": {"model": "sprung_mass"}}')
    assert json.loads(out)["train"]["mass_kg"] == 5750.0


def test_defaults_output_is_accepted_back(capsys, tmp_path):
    _, printed, _ = run(capsys, "defaults")
    path = tmp_path / "full.json"
    path.write_text(printed)
    for source in (str(path), printed):
        status, again, err = run(capsys, "defaults", source)
        assert status == 0, err
        assert again == printed, f"{source[:20]!r} reads back to the same config"


def test_defaults_of_a_partial_config_fills_the_rest(capsys):
    status, out, _ = run(capsys, "defaults", '{"speed_kmh": 350, "bridge": {"span_m": 30}}')
    full = json.loads(out)
    assert status == 0
    assert (full["speed_kmh"], full["bridge"]["span_m"]) == (350.0, 30.0), "given keys kept"
    assert full["bridge"]["damping_ratio"] == 0.02, "omitted keys at the paper's value"


def test_inline_json_config(capsys):
    status, out, err = run(capsys, "modes", ' {"bridge": {"span_m": 30}, "solver": {"n_modes": 4}}')
    assert status == 0, err
    longer = json.loads(out)["frequencies_hz"]["vertical"][0]
    _, out, _ = run(capsys, "modes", '{"solver": {"n_modes": 4}}')
    assert longer < json.loads(out)["frequencies_hz"]["vertical"][0], "30 m span: lower f1"


def test_stdin_config(capsys, monkeypatch):
    status, out, err = run(capsys, "modes", "-", stdin='{"solver": {"n_modes": 3}}',
                           monkeypatch=monkeypatch)
    assert status == 0, err
    assert json.loads(out)["n_modes"] == 3, "read from stdin"


@pytest.mark.parametrize("argv,stdin,expected", [
    (("passage", '{"bridge": {"damping_ratio": 0.3}}'), None,
     "bridge.damping_ratio = 0.3: must be >= 0 and < 0.2"),
    (("passage", "-"), '{"speed_kmh": 700}', "speed_kmh = 700: must be > 0 and <= 600"),
    (("defaults", "-"), '{"solver": {"n_modes": 0}}', "solver.n_modes = 0: must be >= 1"),
    (("defaults", '{"bridge": {"spam_m": 1}}'), None, "bridge.spam_m"),
    (("defaults", "-"), "[1, 2]", "config on stdin must be a JSON object"),
    (("defaults", '{"speed_kmh": '), None, "config (inline JSON) is not valid JSON"),
    (("generate", "--n-samples", "2", "--out", "unused.csv", "--config", "-"),
     '{"irregularity": {"min_wavelength_m": 0.01}}',
     "irregularity.min_wavelength_m = 0.01: must be > 0.05 and <= 1000"),
    (("stream", '{"train": {"n_cars": 30}}', "--n", "1", "--out", "unused.jsonl"), None,
     "train.n_cars = 30: must be >= 1 and <= 20"),
])
def test_bad_config_exits_2_naming_key_and_range(capsys, monkeypatch, tmp_path, argv, stdin,
                                                 expected):
    monkeypatch.chdir(tmp_path)
    status, out, err = run(capsys, *argv, stdin=stdin, monkeypatch=monkeypatch)
    assert status == EXIT_BAD_INPUT, (status, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0], err
    assert out == "" and not list(tmp_path.iterdir()), "nothing written for a bad config"


def test_union_error_names_the_key_not_the_member_type(capsys):
    """Before: ``train.carbody_mass_kg.float = 'x': ...; train.carbody_mass_kg.tuple[...]``."""
    status, _, err = run(capsys, "defaults", '{"train": {"carbody_mass_kg": "x"}}')
    assert status == EXIT_BAD_INPUT
    assert "train.carbody_mass_kg = 'x': " in err and ".float" not in err, err
    assert err.count("carbody_mass_kg") == 1, f"one key, one mention: {err}"


def test_generate_takes_its_config_from_stdin(capsys, monkeypatch, tmp_path):
    config = {"train": {"model": "moving_force"}, "solver": {"n_modes": 4}}
    out_csv = tmp_path / "d.csv"
    status, out, err = run(
        capsys, "generate", "--n-samples", "2", "--workers", "1", "--no-progress",
        "--out", str(out_csv), "--config", "-", stdin=json.dumps(config), monkeypatch=monkeypatch)
    assert status == 0, err
    assert json.loads(out)["n_ok"] == 2
    sidecar = json.loads(out_csv.with_suffix(".json").read_text())
    assert sidecar["base_config"]["train"]["model"] == "moving_force", "stdin config used"
