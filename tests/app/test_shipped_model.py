"""The shipped surrogate under models/paper-23m: loads, serves, is gated and does not saturate."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from fastapi.testclient import TestClient

from app.limits import DEFAULT_LIMITS, OUTPUT_LIMITS
from app.main import create_app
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


def _search_rays() -> np.ndarray:
    """Rays from the paper's point along each input, up and down by factors up to 1e4.

    The inputs go far beyond what a passage request may carry: the question is whether the
    model has a ceiling, not what it predicts for a real train (those get ``unknown``).
    """
    centre = np.array([3.45e10, 0.02, 44_000.0, 300.0])
    rays = []
    for factor in np.geomspace(1.0, 1e4, 60):
        for k in range(4):
            for scale in (factor, 1.0 / factor):
                point = centre.copy()
                point[k] *= scale
                rays.append(point)
    return np.array(rays)


@pytest.mark.parametrize("card", SHIPPED, ids=[p.parent.name for p in SHIPPED])
def test_no_output_of_the_shipped_model_saturates(card: Path) -> None:
    """Somewhere along the rays of :func:`_search_rays` every expected response exceeds 3x its
    default limit: the surrogate carries the trend beyond its data instead of flattening out
    below the limit (a saturating network would say "safe" wherever it does not know)."""
    model = Surrogate(card.parent)
    names = [f.name for f in model.features]
    x = _search_rays()[:, [["elastic_modulus_pa", "damping_ratio", "carbody_mass_kg",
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
