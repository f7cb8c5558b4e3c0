"""Command line: ``python -m app.cli migrate|register|serve``."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from sqlalchemy import func, select
from sqlalchemy.engine import make_url

from app.settings import Settings, get_settings

#: Exit code of ``register``/``serve`` when no model can be served.
NOTHING_TO_SERVE = 3


def _sqlite_file(database_url: str) -> Path | None:
    """The SQLite database file of ``database_url`` (None for other databases / memory)."""
    url = make_url(database_url)
    if url.get_backend_name() != "sqlite" or not url.database or url.database == ":memory:":
        return None
    return Path(url.database).resolve()


def _register(settings: Settings) -> tuple[dict[str, object], int]:
    """Migrate and register; returns the summary of what was found and the exit code.

    A new SQLite database is not created when the models directory holds no model card: the
    summary names the directory looked at instead.
    """
    from app.main import bootstrap
    from app.orm import ModelRow

    models_dir = settings.models_dir.resolve()
    cards = sorted(models_dir.glob("*/*/card.json")) if models_dir.is_dir() else []
    found: dict[str, object] = {
        "models_dir": str(models_dir),
        "models_dir_exists": models_dir.is_dir(),
        "cards_found": len(cards),
    }
    db_file = _sqlite_file(settings.database_url)
    if not cards and db_file is not None and not db_file.exists():
        reason = "models directory absent" if not models_dir.is_dir() else "no model card found"
        return {**found, "database": str(db_file), "database_created": False,
                "error": f"{reason} under MODELS_DIR={models_dir}; nothing to serve (set "
                "MODELS_DIR, or run from the repository root)"}, NOTHING_TO_SERVE
    rt = bootstrap(settings)
    with rt.sessions() as session:
        registered = session.scalar(select(func.count()).select_from(ModelRow)) or 0
    active = {b: m.active_model_version for b, m in sorted(rt.bridges.items())}
    rt.engine.dispose()
    summary: dict[str, object] = {
        **found, "models_registered": registered,
        "bridges": sorted(rt.bridges), "active_models": active,
    }
    if not any(active.values()):
        summary["error"] = f"no active model ({registered} registered); nothing to serve"
        return summary, NOTHING_TO_SERVE
    return summary, 0


def main(argv: list[str] | None = None) -> int:
    """Entry point; returns the exit code."""
    parser = argparse.ArgumentParser(prog="python -m app.cli", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("migrate", help="upgrade the database to the newest schema")
    sub.add_parser(
        "register",
        help="migrate, add the default bridge, register MODELS_DIR; exit code "
        f"{NOTHING_TO_SERVE} when no model can be served",
    )
    serve = sub.add_parser("serve", help="migrate, register, then run uvicorn")
    serve.add_argument("--host", default="127.0.0.1")
    serve.add_argument("--port", type=int, default=8000)
    serve.add_argument("--workers", type=int, default=1,
                       help="uvicorn worker processes (1 = in this process)")
    args = parser.parse_args(argv)
    settings = get_settings()
    if args.command == "migrate":
        from app.db import migrate

        migrate(settings.database_url)
        return 0
    if args.command == "serve" and not 1 <= args.workers <= 64:
        parser.error(f"--workers must lie in 1..64, got {args.workers}")
    summary, code = _register(settings)
    print(json.dumps(summary), file=sys.stderr if args.command == "serve" else sys.stdout)
    if args.command == "register":
        return code
    if code != 0:
        print("serving anyway: /health/ready answers 503 until a model is active",
              file=sys.stderr)
    from app.server import serve as run_server

    run_server(args.host, args.port, args.workers, settings)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
