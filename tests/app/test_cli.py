"""``python -m app.cli``: migrate and register."""

from __future__ import annotations

import json
import os
import subprocess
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


def _register_in(cwd: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
                 **env: str) -> tuple[int, dict[str, object]]:
    """``register`` run from ``cwd`` with only ``env`` set (default relative paths otherwise)."""
    for name in ("DATABASE_URL", "MODELS_DIR", "RETRAINED_MODELS_DIR"):
        monkeypatch.delenv(name, raising=False)
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    monkeypatch.chdir(cwd)
    get_settings.cache_clear()
    try:
        code = cli.main(["register"])
    finally:
        get_settings.cache_clear()
    return code, json.loads(capsys.readouterr().out)


def test_register_elsewhere_creates_no_empty_database(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
) -> None:
    code, out = _register_in(tmp_path, monkeypatch, capsys)
    assert code == cli.NOTHING_TO_SERVE
    assert out["models_dir"] == str(tmp_path / "models") and out["models_dir_exists"] is False
    assert "models directory absent" in str(out["error"])
    assert out["database_created"] is False
    assert not (tmp_path / "data").exists(), "no empty database left behind"


def test_register_with_an_empty_models_dir_says_no_card(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
) -> None:
    (tmp_path / "models" / "paper-23m").mkdir(parents=True)
    code, out = _register_in(tmp_path, monkeypatch, capsys)
    assert code == cli.NOTHING_TO_SERVE and out["cards_found"] == 0
    assert "no model card found" in str(out["error"])
    assert not (tmp_path / "data").exists()


def test_register_of_an_existing_database_without_models_dir(
    tmp_path: Path, models_dir: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    db = f"sqlite:///{tmp_path / 'kept.db'}"
    assert _register_in(tmp_path, monkeypatch, capsys, DATABASE_URL=db,
                        MODELS_DIR=str(models_dir))[0] == 0
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    code, out = _register_in(elsewhere, monkeypatch, capsys, DATABASE_URL=db)
    assert code == 0, out  # the database already records a model that is still on disk
    assert out["models_dir_exists"] is False and out["models_registered"] == 1
    assert out["active_models"] == {"paper-23m": "1"}


def test_serve_prepares_the_metrics_directory(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from app import server

    stale = tmp_path / "metrics" / "counter_123.db"
    stale.parent.mkdir()
    stale.write_bytes(b"old run")
    monkeypatch.setenv("PROMETHEUS_MULTIPROC_DIR", str(stale.parent))
    server._multiprocess_metrics_dir(1)
    assert stale.parent.is_dir() and not stale.exists(), "a previous run's samples are dropped"

    monkeypatch.delenv("PROMETHEUS_MULTIPROC_DIR")
    server._multiprocess_metrics_dir(1)
    assert "PROMETHEUS_MULTIPROC_DIR" not in os.environ, "one worker: in-memory metrics"
    server._multiprocess_metrics_dir(2)
    assert Path(os.environ["PROMETHEUS_MULTIPROC_DIR"]).is_dir(), "several: a fresh directory"


def test_serve_refuses_a_worker_count_out_of_range(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as stop:
        cli.main(["serve", "--workers", "0"])
    assert stop.value.code == 2
    assert "--workers must lie in 1..64, got 0" in capsys.readouterr().err


def test_make_serve_passes_host_port_and_workers() -> None:
    repo = Path(__file__).resolve().parents[2]
    # Not the variables of an enclosing `make test` (they add "Entering directory" lines).
    outer = ("PORT", "WORKERS", "MAKEFLAGS", "MAKELEVEL", "MFLAGS")
    env = {k: v for k, v in os.environ.items() if k not in outer}
    env["HOST"] = "from-the-shell"
    dry = subprocess.run(["make", "-n", "serve", "PORT=8123", "HOST=0.0.0.0", "WORKERS=2"],
                         cwd=repo, capture_output=True, text=True, check=True, env=env)
    assert dry.stdout.splitlines()[-1].endswith(
        "-m app.cli serve --host 0.0.0.0 --port 8123 --workers 2")
    default = subprocess.run(["make", "-n", "serve"], cwd=repo, capture_output=True, text=True,
                             check=True, env=env)
    assert default.stdout.splitlines()[-1].endswith(
        "-m app.cli serve --host 127.0.0.1 --port 8000 --workers 1")
