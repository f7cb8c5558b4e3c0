"""Command line: ``python -m app.cli migrate|register|serve|archive``."""

from __future__ import annotations

import argparse
import json
import sys
from datetime import UTC, datetime, timedelta
from pathlib import Path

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
    from app.repositories import models as model_repo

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
        registered = model_repo.count(session)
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


def _utc_time(value: str) -> datetime:
    """``--before``: an ISO 8601 date or time; without a zone it is UTC."""
    try:
        when = datetime.fromisoformat(value)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(
            f"not an ISO 8601 date or time: {value!r} (e.g. 2026-01-01 or "
            "2026-01-01T00:00:00Z)") from exc
    return when.replace(tzinfo=UTC) if when.tzinfo is None else when.astimezone(UTC)


def _count(n: int, noun: str) -> str:
    return f"{n} {noun}{'' if n == 1 else 's'}"


def _archive(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    """``archive``: passages older than the retention (or ``--before``) to Parquet files."""
    from pydantic import ValidationError
    from sqlalchemy.exc import SQLAlchemyError
    from tqdm import tqdm

    from app.archive import (
        DEFAULT_ROWS_PER_FILE,
        MAX_ROWS_PER_FILE,
        Archive,
        ArchiveError,
        open_database,
    )

    try:
        settings = get_settings()
    except ValidationError as exc:
        parser.error(f"invalid settings: {exc}")
    rows_per_file = DEFAULT_ROWS_PER_FILE if args.rows_per_file is None else args.rows_per_file
    if not 1 <= rows_per_file <= MAX_ROWS_PER_FILE:
        parser.error(f"--rows-per-file must lie in 1..{MAX_ROWS_PER_FILE}, got {rows_per_file}")
    cutoff = args.before
    if cutoff is None:
        if settings.passage_retention_days is None:
            parser.error("no cutoff: PASSAGE_RETENTION_DAYS is unset (passages are kept for "
                         "ever) and --before is not given")
        cutoff = datetime.now(UTC) - timedelta(days=settings.passage_retention_days)
    root = settings.archive_dir.resolve()
    try:
        engine = open_database(settings.database_url)
        try:
            archive = Archive(engine, root, cutoff, rows_per_file)
            with tqdm(total=archive.due, unit="passage", file=sys.stderr,
                      disable=not sys.stderr.isatty()) as bar:
                def line(text: str) -> None:
                    bar.write(text, file=sys.stdout)
                    sys.stdout.flush()

                summary = archive.run(args.dry_run, line, bar.update)
        finally:
            engine.dispose()
    except (ArchiveError, SQLAlchemyError, OSError) as exc:
        print(f"archive failed: {exc}", file=sys.stderr)
        return 1
    verb = "would archive" if args.dry_run else "archived"
    done = (f"{verb} {_count(summary.passages, 'passage')} in "
            f"{_count(summary.files, 'file')} under {root} (passed before {cutoff.isoformat()})")
    if summary.completed_files:
        done += (f"; {_count(summary.completed_passages, 'passage')} already in "
                 f"{_count(summary.completed_files, 'file')} of an interrupted run "
                 f"{'would be ' if args.dry_run else ''}deleted")
    if summary.temporary_removed:
        done += (f"; {_count(summary.temporary_removed, 'unfinished file')} of an interrupted "
                 f"run {'would be ' if args.dry_run else ''}removed")
    if summary.kept:
        done += (f"; {_count(summary.kept, 'older passage')} kept (on SQLite the newest "
                 "stored one, measured ones after the learnt state's checkpoint)")
    print(done, flush=True)
    return 0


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
    archive = sub.add_parser(
        "archive",
        help="write passages that passed before now - PASSAGE_RETENTION_DAYS (or --before) to "
        "Parquet files under ARCHIVE_DIR, verify each, then delete its passages; safe to "
        "interrupt and re-run (docs/service.md)")
    archive.add_argument("--before", type=_utc_time, default=None,
                         help="archive the passages that passed before this ISO 8601 date or "
                         "time (UTC unless it has a zone) instead of the retention's cutoff")
    archive.add_argument("--dry-run", action="store_true",
                         help="only list the files that would be written")
    archive.add_argument("--rows-per-file", type=int, default=None,
                         help="passages per file at most (default 10000)")
    args = parser.parse_args(argv)
    if args.command == "archive":
        return _archive(args, parser)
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
