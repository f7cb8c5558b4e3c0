"""Model registry defects: malformed cards are skipped, a registered version is immutable,
admin errors name models, not server paths."""

from __future__ import annotations

import json
import logging
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest
from fastapi.testclient import TestClient

from app.main import create_app
from app.settings import Settings
from app.surrogate import file_sha256
from tests.app.conftest import ADMIN
from tests.app.modelfactory import build_model


def _audited(caplog: pytest.LogCaptureFixture, event: str) -> list[dict[str, object]]:
    return [r.audit for r in caplog.records  # type: ignore[attr-defined]
            if r.name == "bridgesafe.audit" and r.audit["event"] == event]  # type: ignore[attr-defined]


def _edit_card(model_dir: Path, edit: Callable[[dict[str, object]], None]) -> None:
    path = model_dir / "card.json"
    card = json.loads(path.read_text())
    edit(card)
    path.write_text(json.dumps(card))


def _set_feature(key: str, value: object) -> Callable[[dict[str, object]], None]:
    def edit(card: dict[str, object]) -> None:
        card["features"][0][key] = value  # type: ignore[index]
    return edit


@pytest.mark.parametrize("edit", [
    _set_feature("min", "abc"),
    _set_feature("max", None),
    _set_feature("name", ["a", "list"]),
    lambda card: card.update(outputs=None),
], ids=["min-abc", "max-null", "name-list", "outputs-null"])
def test_a_malformed_card_is_logged_audited_and_skipped(
    make_settings: Callable[..., Settings], models_dir: Path, caplog: pytest.LogCaptureFixture,
    edit: Callable[[dict[str, object]], None],
) -> None:
    _edit_card(build_model(models_dir, "paper-23m", "2"), edit)
    caplog.set_level(logging.INFO, logger="bridgesafe.audit")
    with TestClient(create_app(make_settings())) as c:
        assert c.get("/health/ready").status_code == 200
        listing = c.get("/v1/bridges/paper-23m/models").json()
    assert [(m["version"], m["active"]) for m in listing] == [("1", True)]
    refused = _audited(caplog, "model.refused")
    assert [r["model"] for r in refused] == ["paper-23m/2"], refused
    assert str(models_dir) not in str(refused[0]["reason"])


def _resign(model_dir: Path, tmp_path: Path) -> str:
    """Replace the model file by another valid one and update the card's sha256 to match."""
    other = build_model(tmp_path / "other", "paper-23m", model_dir.name, seed=5)
    shutil.copyfile(other / "model.onnx", model_dir / "model.onnx")
    sha = file_sha256(model_dir / "model.onnx")
    _edit_card(model_dir, lambda card: card["onnx"].update(sha256=sha))  # type: ignore[attr-defined]
    return sha


def test_a_resigned_version_is_refused_consistently_also_after_restarts(
    make_settings: Callable[..., Settings], models_dir: Path, tmp_path: Path,
    caplog: pytest.LogCaptureFixture,
) -> None:
    v2 = build_model(models_dir, "paper-23m", "2")
    with TestClient(create_app(make_settings())) as c:
        registered = c.get("/v1/bridges/paper-23m/models/2").json()["sha256"]
        assert c.post("/v1/bridges/paper-23m/models/1/activate", headers=ADMIN).status_code == 200
    new_sha = _resign(v2, tmp_path)
    assert new_sha != registered
    caplog.set_level(logging.INFO, logger="bridgesafe.audit")
    for _restart in range(2):
        caplog.clear()
        with TestClient(create_app(make_settings())) as c:
            assert c.get("/v1/bridges/paper-23m/models/2").json()["sha256"] == registered
            resp = c.post("/v1/bridges/paper-23m/models/2/activate", headers=ADMIN)
            assert resp.status_code == 422, resp.text
            assert "paper-23m/2" in resp.json()["detail"]
            assert str(tmp_path) not in resp.text, "no server path in an admin answer"
            body = c.post("/v1/passages", json={"bridge_id": "paper-23m", "speed_kmh": 300})
            assert body.json()["model_version"] == "1"
        refused = _audited(caplog, "model.refused")
        assert [r["model"] for r in refused] == ["paper-23m/2", "paper-23m/2"], refused
        assert "immutable" in str(refused[0]["reason"])


def test_a_tampered_model_is_refused_naming_the_model_not_its_path(
    make_settings: Callable[..., Settings], models_dir: Path, tmp_path: Path,
) -> None:
    v2 = build_model(models_dir, "paper-23m", "2")
    with TestClient(create_app(make_settings())) as c:
        onnx_file = v2 / "model.onnx"
        onnx_file.write_bytes(onnx_file.read_bytes() + b"\0")
        resp = c.post("/v1/bridges/paper-23m/models/2/activate", headers=ADMIN)
    assert resp.status_code == 422
    assert "paper-23m/2" in resp.json()["detail"]
    assert str(tmp_path) not in resp.text
