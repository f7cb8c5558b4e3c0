"""The service's probabilities against 600 car31 simulations it has never seen.

``models/paper-23m/datasets/table3-n600-seed301.csv`` is a fresh Table-3 campaign of the full
train-bridge model (``python -m simcore generate --plan table3 --n-samples 600 --seed 301``,
each passage its own irregularity sample). For lowered limits where about 1 passage in 8
exceeds, the observed fraction's Clopper-Pearson interval and the service's crude Monte-Carlo
interval (preset ``paper_table3``, the campaign's distributions) must overlap.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Iterator

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from app.reliability.methods import clopper_pearson
from tests.app.conftest import SHIPPED_MODELS

DATASET = SHIPPED_MODELS / "paper-23m" / "datasets" / "table3-n600-seed301.csv"
#: Lowered limits, output units, each exceeded by 10-20 % of the simulated passages.
LIMITS = {
    "max_midspan_displacement_m": 0.00085,
    "max_deck_acceleration_m_s2": 1.2,
    "max_wheel_unloading_rate": 0.19,
    "max_carbody_vertical_acceleration_m_s2": 0.7,
}


@pytest.fixture(scope="module")
def passages() -> list[dict[str, str]]:
    sidecar = json.loads(DATASET.with_suffix(".json").read_text())
    assert sidecar["plan"]["plan"] == "table3" and sidecar["plan"]["seed"] == 301
    rows = [r for r in csv.DictReader(DATASET.open()) if r["status"] == "ok"]
    assert len(rows) >= 590
    return rows


@pytest.fixture(scope="module")
def shipped(tmp_path_factory: pytest.TempPathFactory) -> Iterator[TestClient]:
    from app.settings import Settings

    db = tmp_path_factory.mktemp("db") / "test.db"
    settings = Settings(database_url=f"sqlite:///{db}", models_dir=SHIPPED_MODELS,
                        admin_api_key="k", onnx_threads=1)
    with TestClient(create_app(settings)) as client:
        yield client


@pytest.mark.parametrize("criterion", sorted(LIMITS))
def test_probability_agrees_with_the_simulated_passages(
    criterion: str, passages: list[dict[str, str]], shipped: TestClient
) -> None:
    limit = LIMITS[criterion]
    k = sum(float(r[criterion]) > limit for r in passages)
    n = len(passages)
    assert 0.05 < k / n < 0.3
    low, high = clopper_pearson(k, n)
    resp = shipped.post("/v1/reliability", json={
        "bridge_id": "paper-23m", "criterion": criterion, "limit": limit,
        "preset": "paper_table3", "method": "crude_monte_carlo", "target_cov": 0.02, "seed": 0,
    })
    assert resp.status_code == 200, resp.text
    result = resp.json()["results"][0]
    ci = result["confidence_interval"]
    assert ci["low"] <= high and low <= ci["high"], (k / n, (low, high), result["probability"], ci)
