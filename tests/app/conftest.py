"""Fixtures: a real temporary SQLite file, real small ONNX models, the app with its lifespan."""

from __future__ import annotations

from collections.abc import Callable, Iterator
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from app.settings import Settings
from tests.app.modelfactory import build_model

ADMIN_KEY = "test-admin-key"
ADMIN = {"X-API-Key": ADMIN_KEY}
#: The shipped surrogate, tested as well once simcore has exported it.
SHIPPED_MODELS = Path(__file__).resolve().parents[2] / "models"


@pytest.fixture
def models_dir(tmp_path: Path) -> Path:
    """A models/ tree holding one small real model, paper-23m version 1."""
    root = tmp_path / "models"
    build_model(root, "paper-23m", "1")
    return root


@pytest.fixture
def make_settings(tmp_path: Path, models_dir: Path) -> Callable[..., Settings]:
    """Settings on a fresh SQLite file; keyword arguments override fields."""

    def make(**overrides: object) -> Settings:
        values: dict[str, object] = {
            "database_url": f"sqlite:///{tmp_path / 'db' / 'test.db'}",
            "models_dir": models_dir,
            "admin_api_key": ADMIN_KEY,
            "retrain_target": "tests.app.retrainfactory:retrain_small",
            "onnx_threads": 1,
        }
        values.update(overrides)
        return Settings(**values)  # type: ignore[arg-type]

    return make


@pytest.fixture
def client(make_settings: Callable[..., Settings]) -> Iterator[TestClient]:
    """TestClient with the lifespan running (DB migrated, model loaded)."""
    with TestClient(create_app(make_settings())) as test_client:
        yield test_client

