"""``modes`` and ``passage`` on the example continuous girder (examples/), in this process."""

import json
from pathlib import Path

import numpy as np
import pytest

from tests.cli.test_cli import run_main, write

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "continuous-2x23.1m.json"


def test_modes_of_the_two_span_example(capsys):
    proc = run_main(capsys, "modes", str(EXAMPLE))
    assert proc.returncode == 0, proc.stderr
    vertical = json.loads(proc.stdout)["frequencies_hz"]["vertical"]
    # two equal spans: the simply supported span's f1 (lambda L = pi), then lambda L = 3.9266
    assert vertical[0] == pytest.approx(7.378, abs=1e-3)
    assert vertical[1] / vertical[0] == pytest.approx((3.9266 / np.pi) ** 2, rel=1e-3)


def test_passage_reports_every_span_and_the_governing_one(capsys, tmp_path):
    cfg = json.loads(EXAMPLE.read_text())
    cfg["train"] = {"model": "moving_force", "n_cars": 2}
    cfg["solver"] = {"dt_s": 1e-3}
    npz = tmp_path / "h.npz"
    proc = run_main(capsys, "passage", write(tmp_path, cfg), "--save-histories", str(npz))
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    by_span = [out[f"max_midspan_displacement_span_{k}_m"] for k in (1, 2)]
    assert "max_midspan_displacement_span_3_m" not in out and min(by_span) > 1e-4
    assert out["max_midspan_displacement_m"] == max(by_span), "the maximum over the spans"
    assert by_span[out["governing_span_displacement"] - 1] == max(by_span)
    acc = [out[f"max_deck_acceleration_span_{k}_m_s2"] for k in (1, 2)]
    assert out["max_deck_acceleration_m_s2"] == max(acc)
    assert acc[out["governing_span_acceleration"] - 1] == max(acc)
    for quantity in ("displacement_under_track", "lateral_displacement"):
        assert out[f"max_midspan_{quantity}_m"] == max(
            out[f"max_midspan_{quantity}_span_{k}_m"] for k in (1, 2))
    with np.load(npz) as data:
        assert data["observation_displacement_m"].shape == (data["time_s"].size, 2)
        np.testing.assert_array_equal(
            data["midspan_displacement_m"],
            data["observation_displacement_m"][:, out["governing_span_displacement"] - 1])
