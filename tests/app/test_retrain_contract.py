"""The service's retrain vocabulary equals simcore's retrain module (app never imports simcore).

The minimum of ``n_samples`` and the plan names are copied into ``app.schemas.models``; this
test is the only place that imports both sides.
"""

from __future__ import annotations

import inspect
from pathlib import Path

from app.schemas.bridges import DEFAULT_BRIDGE
from app.schemas.models import MIN_RETRAIN_SAMPLES, RETRAIN_PLANS, RetrainIn
from app.services.bridges import _new_row, simcore_bridge_config, to_out
from app.services.retrain import worker_kwargs
from simcore import retrain
from simcore.config import BridgeConfig


def test_minimum_samples_equal_simcore() -> None:
    assert MIN_RETRAIN_SAMPLES == retrain.MIN_RETRAIN_SAMPLES
    assert RetrainIn.model_json_schema()["properties"]["n_samples"]["minimum"] == (
        retrain.MIN_RETRAIN_SAMPLES)


def test_plans_equal_simcore() -> None:
    assert RETRAIN_PLANS == retrain.RETRAIN_PLANS


def test_the_service_passes_what_simcore_retrain_takes(tmp_path: Path) -> None:
    """Every keyword the worker sends is a retrain parameter, and the bridge is valid there."""
    bridge = simcore_bridge_config(to_out(_new_row(DEFAULT_BRIDGE)))
    req = RetrainIn(bridge_id="paper-23m", plan="table3", n_samples=100)
    sent = worker_kwargs(req, bridge, tmp_path, "2", tmp_path / "paper-23m" / "1")
    parameters = inspect.signature(retrain.retrain).parameters
    assert {*sent, "progress"} <= set(parameters)
    required = {n for n, p in parameters.items() if p.default is inspect.Parameter.empty}
    assert required <= set(sent)
    assert BridgeConfig(**sent["bridge"]) == BridgeConfig(), "the full paper bridge"
