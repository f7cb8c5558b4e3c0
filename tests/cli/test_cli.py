"""The CLI: JSON on stdout (``python -m simcore`` once, ``main`` in this process otherwise), bad
configs exit 2 naming the key."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from simcore.cli import main
from simcore.config import PassageConfig
from simcore.passage import run_passage
from tests.physics.test_sprung_mass import VBI_2D


def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "simcore", *args], capture_output=True,
                          text=True, timeout=120, check=False)


def run_main(capsys, *args: str) -> subprocess.CompletedProcess:
    """``main(args)`` in this process: the same parser and commands as ``python -m simcore``
    (run as a module by :func:`test_modes_prints_frequencies`) without its seconds of
    start-up."""
    status = main(list(args))
    out, err = capsys.readouterr()
    return subprocess.CompletedProcess(args, status, out, err)


def write(tmp_path: Path, data: object, name: str = "c.json") -> str:
    path = tmp_path / name
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    return str(path)


def test_modes_prints_frequencies(tmp_path):
    proc = run_cli("modes", write(tmp_path, {}))
    assert proc.returncode == 0, proc.stderr
    freqs = json.loads(proc.stdout)["frequencies_hz"]
    assert freqs["vertical"][0] == pytest.approx(7.378, abs=1e-3), "Table 2 f1 = 7.38 Hz"
    assert set(freqs) == {"vertical", "lateral", "torsional"}, "grouped by kind"


def test_passage_json_histories_and_plot(capsys, tmp_path):
    cfg = {"train": {"model": "moving_force"}}
    npz, png = tmp_path / "h.npz", tmp_path / "p.png"
    proc = run_main(capsys, "passage", write(tmp_path, cfg), "--save-histories", str(npz),
                    "--plot", str(png))
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    ref = run_passage(PassageConfig.model_validate(cfg)).summary()
    for key in ("max_midspan_displacement_m", "max_midspan_lateral_displacement_m",
                "max_deck_acceleration_m_s2", "converged", "iterations", "wall_time_s",
                "max_midspan_displacement_under_track_m", "frequency_band_hz"):
        assert key in out, f"summary key {key}"
    assert out["max_midspan_displacement_m"] == pytest.approx(
        ref["max_midspan_displacement_m"], rel=1e-9), "CLI = library result"
    with np.load(npz) as data:
        assert data["time_s"].shape == data["midspan_displacement_m"].shape, "histories saved"
    assert png.stat().st_size > 1000, "plot written"


def test_iterative_plot_draws_every_run(capsys, tmp_path):
    png = tmp_path / "it.png"
    cfg = {**json.loads(json.dumps(VBI_2D)), "solver": {"tolerance": 1e-4}}
    proc = run_main(capsys, "passage", write(tmp_path, cfg), "--plot", str(png))
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["iterations"] >= 2, "iterative solver ran several times"
    assert png.exists(), "plot written"


@pytest.mark.parametrize("config,key", [
    ({"bridge": {"span_m": -1}}, "bridge.span_m"),
    ({"bridge": {"damping_ratio": 0.3}}, "bridge.damping_ratio"),
    ({"bridge": {"n_elements": 1}}, "bridge.n_elements"),
    ({"speed_kmh": 0}, "speed_kmh"),
    ({"speed_kmh": 700}, "speed_kmh"),
    ({"bridge": {"spam_m": 1}}, "bridge.spam_m"),
    ({"train": {"model": "tgv"}}, "train.model"),
    ({"solver": {"dt_s": "fast"}}, "solver.dt_s"),
])
def test_bad_config_exits_2_naming_the_key(capsys, tmp_path, config, key):
    proc = run_main(capsys, "passage", write(tmp_path, config))
    assert proc.returncode == 2, f"exit code for {config}: {proc.returncode}"
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and key in lines[0], f"one line naming {key}: {proc.stderr!r}"


def test_range_is_stated(capsys, tmp_path):
    proc = run_main(capsys, "modes", write(tmp_path, {"bridge": {"damping_ratio": 0.3}}))
    assert "must be >= 0 and < 0.2" in proc.stderr, proc.stderr


@pytest.mark.parametrize("content", ["{not json", "[1, 2]"])
def test_unparsable_config_exits_2(capsys, tmp_path, content):
    proc = run_main(capsys, "passage", write(tmp_path, content))
    assert proc.returncode == 2 and len(proc.stderr.strip().splitlines()) == 1, proc.stderr


def test_missing_file_exits_2(capsys, tmp_path):
    proc = run_main(capsys, "passage", str(tmp_path / "absent.json"))
    assert proc.returncode == 2 and "cannot read" in proc.stderr, proc.stderr
