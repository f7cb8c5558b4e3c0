"""The shipped surrogate under models/paper-23m: loads, serves, is gated and does not saturate."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.limits import DEFAULT_LIMITS, OUTPUT_LIMITS
from app.main import create_app
from app.schemas.passages import PASSAGE_RANGES
from app.settings import Settings
from app.surrogate import Surrogate
from tests.app.conftest import SHIPPED_MODELS

SHIPPED = sorted(SHIPPED_MODELS.glob("paper-23m/*/card.json"))
assert SHIPPED, "the default model models/paper-23m/<version> must be shipped"
#: Span of the paper's bridge, m (the deflection limit is span * deflection_ratio).
SPAN_M = 23.1


@pytest.mark.parametrize("card", SHIPPED, ids=[p.parent.name for p in SHIPPED])
def test_shipped_model_loads_verifies_and_passed_its_gate(card: Path) -> None:
    model = Surrogate(card.parent)
    assert model.bridge_id == "paper-23m"
    assert "max_midspan_displacement_m" in model.outputs
    assert model.card.gate_passed, f"gate reasons: {model.card.gate and model.card.gate.reasons}"


def _search_grid() -> np.ndarray:
    """E, damping, car-body mass, speed over the physically possible passage ranges."""
    r = PASSAGE_RANGES
    e = np.geomspace(r["elastic_modulus_pa"].low * 1.01, r["elastic_modulus_pa"].high, 30)
    zeta = np.array([0.001, 0.003, 0.01, 0.02, 0.035, 0.1, 0.3])
    mass = np.array([20_000.0, 44_000.0, 100_000.0, r["carbody_mass_kg"].high])
    speed = np.linspace(20.0, r["speed_kmh"].high, 80)
    grid = np.meshgrid(e, zeta, mass, speed, indexing="ij")
    return np.column_stack([g.ravel() for g in grid])


@pytest.mark.parametrize("card", SHIPPED, ids=[p.parent.name for p in SHIPPED])
def test_no_output_of_the_shipped_model_saturates(card: Path) -> None:
    """Somewhere along extreme E, damping and speed every expected response exceeds 3x its
    default limit: the surrogate carries the trend beyond its data instead of flattening out
    below the limit (a saturating network would say "safe" wherever it does not know)."""
    model = Surrogate(card.parent)
    names = [f.name for f in model.features]
    x = _search_grid()[:, [["elastic_modulus_pa", "damping_ratio", "carbody_mass_kg",
                             "speed_kmh"].index(n) for n in names]]
    expected = np.concatenate([model.predict(x[s:s + 16384]).expected
                               for s in range(0, len(x), 16384)])
    for k, name in enumerate(model.outputs):
        limit = DEFAULT_LIMITS[OUTPUT_LIMITS[name]]
        if name == "max_midspan_displacement_m":
            limit *= SPAN_M
        column = np.where(np.isfinite(expected[:, k]), expected[:, k], -np.inf)
        best = int(np.argmax(column))
        assert column[best] > 3 * limit, (
            f"{name}: largest expected value {column[best]:.4g} at "
            f"{dict(zip(names, x[best].tolist(), strict=True))} is not above 3 x {limit:.4g}"
        )


def test_shipped_model_serves_passages_and_paper_exceedance(
    make_settings: Callable[..., Settings],
) -> None:
    with TestClient(create_app(make_settings(models_dir=SHIPPED_MODELS))) as c:
        resp = c.post("/v1/passages", json={"bridge_id": "paper-23m", "speed_kmh": 300})
        assert resp.status_code == 201, resp.text
        body = resp.json()
        disp = next(r for r in body["responses"] if r["name"] == "max_midspan_displacement_m")
        assert 0 < disp["value"] < disp["limit"], "paper: about 1 mm against 14.4 mm"
        low, high = disp["interval_90"]
        assert low < disp["value"] < high
        assert body["verdict"] in ("pass", "warning", "fail") and body["in_domain"] is True
        exc = c.post("/v1/exceedance", json={"bridge_id": "paper-23m", "n_samples": 1_000_000,
                                             "seed": 0}).json()
    assert exc["irregularity_scatter_included"] is True
    assert exc["n_exceedances"] == 0, "paper 4.3: no exceedance of L/1600 in 1e6 samples"
    assert exc["statement"].startswith("No exceedance") and "P < 3.00e-06" in exc["statement"]
