"""``python -m app.cli``: migrate and register."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from app import cli
from app.settings import get_settings


def test_register_prints_bridges_and_active_models(
    tmp_path: Path, models_dir: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    monkeypatch.setenv("DATABASE_URL", f"sqlite:///{tmp_path / 'new' / 'cli.db'}")
    monkeypatch.setenv("MODELS_DIR", str(models_dir))
    get_settings.cache_clear()
    try:
        assert cli.main(["register"]) == 0
    finally:
        get_settings.cache_clear()
    out = json.loads(capsys.readouterr().out)
    assert out["bridges"] == ["paper-23m"] and out["active_models"] == {"paper-23m": "1"}
    assert out["cards_found"] == 1 and out["models_registered"] == 1
    assert (tmp_path / "new" / "cli.db").is_file(), "database directory created"
