"""``simcore stream``: passage requests with measured responses from real car31 runs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from simcore.montecarlo.dataset import read_dataset
from simcore.stream import DEFAULT_SENSOR_NOISE, measured_passages, write_stream


@pytest.fixture(scope="module")
def stream(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("stream") / "damaged.jsonl"
    write_stream({}, 3, seed=5, e_factor=0.9, out=out, workers=1, progress_bar=False)
    return out


def test_requests_carry_the_simulated_traffic_and_noisy_measurements(stream: Path) -> None:
    lines = [json.loads(line) for line in stream.read_text().splitlines()]
    meta = json.loads(stream.with_suffix(".json").read_text())
    sims = read_dataset(stream.with_name("damaged.sims.csv"))
    assert len(lines) == meta["n_passages"] == 3 and meta["simulations"]["n_failed"] == 0
    # the bridge is 0.9 x the paper's 34.5 GPa in every simulation
    assert meta["true_elastic_modulus_pa"] == pytest.approx(3.105e10)
    assert np.all(sims.data["elastic_modulus_pa"] == pytest.approx(3.105e10))
    assert [p["passed_at"] for p in lines] == ["2026-01-01T00:00:00Z", "2026-01-01T00:10:00Z",
                                               "2026-01-01T00:20:00Z"]
    for k, passage in enumerate(lines):
        assert passage["speed_kmh"] == sims.data["speed_kmh"][k]
        assert passage["carbody_mass_kg"] == sims.data["carbody_mass_kg"][k]
        assert set(passage["measured"]) == set(DEFAULT_SENSOR_NOISE)
        for name, (a, r) in DEFAULT_SENSOR_NOISE.items():
            true = sims.data[name][k]
            # noise of std sqrt(a^2 + (r y)^2): within 5 std, and not zero
            assert 0 < abs(passage["measured"][name] - true) < 5 * np.hypot(a, r * true)
    assert 250 < min(p["speed_kmh"] for p in lines) and max(p["speed_kmh"] for p in lines) < 350


def test_noise_is_reproducible_and_has_the_stated_spread(stream: Path) -> None:
    sims = stream.with_name("damaged.sims.csv")
    first = measured_passages(sims, "paper-23m", seed=5)
    assert first == measured_passages(sims, "paper-23m", seed=5)
    other = measured_passages(sims, "paper-23m", seed=6)
    assert first[0]["measured"] != other[0]["measured"]
    # standardised noise over many seeds: mean 0, std 1 (4000 draws: +-0.05)
    true = read_dataset(sims).data["max_midspan_displacement_m"]
    a, r = DEFAULT_SENSOR_NOISE["max_midspan_displacement_m"]
    z = np.array([[(p["measured"]["max_midspan_displacement_m"] - true[k])
                   / np.hypot(a, r * true[k])
                   for k, p in enumerate(measured_passages(sims, "b", seed=s))]
                  for s in range(1334)]).ravel()
    assert abs(z.mean()) < 0.05 and abs(z.std() - 1.0) < 0.05


@pytest.mark.parametrize(("n", "factor", "message"), [
    (0, 1.0, "--n: 0 passages"), (3, 0.0, "--e-factor: 0.0 outside (0, 2]")])
def test_bad_arguments_are_refused(tmp_path: Path, n: int, factor: float, message: str) -> None:
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace("]", r"\]")):
        write_stream({}, n, seed=0, e_factor=factor, out=tmp_path / "s.jsonl", workers=1)
