"""Retention: stored passages older than a cutoff written to Parquet files, verified, then
deleted from the database (``python -m app.cli archive``, docs/service.md).

Files lie under the archive directory as ``<bridge_id>/<YYYY-MM>/part-<first_seq>-<last_seq>
.parquet`` (the UTC month of ``passed_at``; at most ``rows_per_file`` passages each, in ``seq``
order). Each holds the typed columns of :data:`SCHEMA` and ``answer``, the acknowledged answer's
exact JSON, and in its key-value metadata the row count and :func:`content_sha256`.

Crash safety: a file is written under a temporary name, fsynced and renamed; it is read back
and verified (row count, checksum of its own rows, equal to the checksum of the database rows)
before exactly its rows are deleted, in one transaction that checks the rows once more. A run
interrupted at any point leaves a temporary file (removed by the next run) or a verified file
whose rows are still stored: the next run then deletes those rows instead of writing them a
second time.

Old passages that stay in the database (reported as kept): measured passages with a ``seq``
above their bridge's learnt-state checkpoint (the service replays those at start-up,
app.monitoring.monitor).
"""

from __future__ import annotations

import fcntl
import hashlib
import os
import re
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq
from sqlalchemy import ColumnElement, Engine, delete, func, or_, select
from sqlalchemy.engine import make_url

from app.db import make_engine
from app.orm import (
    KNOWN_FEATURE_COLUMNS,
    RESPONSE_COLUMN_KINDS,
    BridgeRow,
    StatePosteriorRow,
    passages_table,
    response_column,
)
from app.passage_codec import answer_json, criterion_name
from app.passage_store import answers
from app.vocab import OUTPUT_NAMES

P = passages_table.c
#: Passages per file at most (memory of one file: about 5 KB per passage).
DEFAULT_ROWS_PER_FILE = 10_000
MAX_ROWS_PER_FILE = 100_000
#: Version of the file layout, in the metadata key ``bridgesafe.archive``.
FORMAT = "1"
_PART = re.compile(r"part-(\d+)-(\d+)\.parquet")
_TMP_GLOB = "*/*/.part-*.parquet.tmp"
_LOCK = ".archive.lock"
_UTC_US = pa.timestamp("us", tz="UTC")

#: Columns of an archive file; floats in SI units (inputs as the service's features, per output
#: ``<output>_value`` expected, ``_characteristic``, ``_utilisation`` (1) and ``_measured``).
SCHEMA = pa.schema(
    [("seq", pa.int64()), ("id", pa.string()), ("bridge_id", pa.string()),
     ("passed_at", _UTC_US), ("created_at", _UTC_US), ("verdict", pa.string()),
     ("governing_criterion", pa.string()), ("max_utilisation", pa.float64()),
     ("in_domain", pa.bool_()), ("monitored", pa.bool_()), ("model_version", pa.string()),
     ("client_passage_id", pa.string())]
    + [(name, pa.float64()) for name in KNOWN_FEATURE_COLUMNS]
    + [(response_column(o, k), pa.float64()) for o in OUTPUT_NAMES for k in RESPONSE_COLUMN_KINDS]
    + [("answer", pa.string())]
)


def _batched(seqs: Sequence[int], n: int = 1000) -> Iterator[Sequence[int]]:
    """``seqs`` in slices of ``n`` (bound parameters of one ``IN (...)`` list)."""
    for i in range(0, len(seqs), n):
        yield seqs[i:i + n]


def _passages(n: int) -> str:
    return f"{n} passage{'' if n == 1 else 's'}"


class ArchiveError(RuntimeError):
    """The archive cannot proceed safely (the message says why and what to do)."""


def content_sha256(seqs: Sequence[int], texts: Sequence[bytes]) -> str:
    """Hex sha256 over the lines ``b"<seq> <answer JSON>\\n"`` in the given (seq) order."""
    h = hashlib.sha256()
    for seq, body in zip(seqs, texts, strict=True):
        h.update(b"%d %s\n" % (seq, body))
    return h.hexdigest()


def month_of(when: datetime) -> datetime:
    """Start of the UTC calendar month of ``when``."""
    when = when.astimezone(UTC)
    return datetime(when.year, when.month, 1, tzinfo=UTC)


def next_month(start: datetime) -> datetime:
    """Start of the month after the month starting at ``start``."""
    return start.replace(year=start.year + start.month // 12, month=start.month % 12 + 1)


def open_database(url: str) -> Engine:
    """Engine on the service's database, which must exist at the newest schema.

    Raises
    ------
    ArchiveError
        No SQLite file at ``url``, or the schema is not at the newest migration.
    """
    from alembic.runtime.migration import MigrationContext
    from alembic.script import ScriptDirectory

    parsed = make_url(url)
    if parsed.get_backend_name() == "sqlite" and parsed.database not in (None, "", ":memory:"):
        if not Path(parsed.database).is_file():
            raise ArchiveError(f"no database file {parsed.database} (DATABASE_URL)")
    engine = make_engine(url)
    with engine.connect() as conn:
        current = set(MigrationContext.configure(conn).get_current_heads())
    heads = set(ScriptDirectory(str(Path(__file__).parent / "migrations")).get_heads())
    if current != heads:
        engine.dispose()
        raise ArchiveError(f"the database is at revision {sorted(current) or 'none'}, this "
                           f"code needs {sorted(heads)}: run python -m app.cli migrate first")
    return engine


@dataclass(frozen=True)
class ArchiveFile:
    """A verified archive file: its passages' seqs (ascending) and checksum."""

    path: Path
    bridge_id: str
    seqs: list[int]
    sha256: str


@dataclass
class Summary:
    """What a run did (or, dry, would do)."""

    files: int = 0
    passages: int = 0
    completed_files: int = 0
    completed_passages: int = 0
    temporary_removed: int = 0
    kept: int = 0


def read_verified(path: Path) -> ArchiveFile:
    """Read an archive file back and check it against its own metadata.

    Raises
    ------
    ArchiveError
        Unreadable, or its row count, seqs or checksum differ from its metadata or name.
    """
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        raise ArchiveError(f"{path}: unreadable ({exc}); its passages stay in the database "
                           "(move the file away and run again to archive them anew)") from exc
    meta = {k.decode(): v.decode() for k, v in (table.schema.metadata or {}).items()
            if k.startswith(b"bridgesafe.")}
    seqs = table.column("seq").to_pylist() if "seq" in table.column_names else []
    texts = ([s.encode() for s in table.column("answer").to_pylist()]
             if "answer" in table.column_names else [])
    name = _PART.fullmatch(path.name)
    problems = []
    if meta.get("bridgesafe.archive") != FORMAT:
        problems.append(f"format {meta.get('bridgesafe.archive')!r}, expected {FORMAT!r}")
    if meta.get("bridgesafe.rows") != str(table.num_rows) or not seqs:
        problems.append(f"{table.num_rows} rows, metadata says {meta.get('bridgesafe.rows')}")
    if seqs != sorted(set(seqs)) or name is None or seqs[:1] + seqs[-1:] != [
            int(name[1]), int(name[2])]:
        problems.append("seqs not ascending or not the range of the file name")
    if len(texts) != len(seqs) or meta.get("bridgesafe.sha256") != content_sha256(seqs, texts):
        problems.append("checksum of the rows differs from the metadata")
    if meta.get("bridgesafe.bridge_id") != path.parent.parent.name:
        problems.append(f"bridge {meta.get('bridgesafe.bridge_id')!r} in another directory")
    if problems:
        raise ArchiveError(f"{path}: fails verification ({'; '.join(problems)}); its passages "
                           "stay in the database (move the file away and run again)")
    return ArchiveFile(path, meta["bridgesafe.bridge_id"], seqs, meta["bridgesafe.sha256"])


class Archive:
    """Archive of the passages that passed before ``cutoff`` into ``root`` (module docstring).

    ``rows_per_file`` caps the passages of one file (1..MAX_ROWS_PER_FILE).
    """

    def __init__(self, engine: Engine, root: Path, cutoff: datetime,
                 rows_per_file: int = DEFAULT_ROWS_PER_FILE) -> None:
        self.engine, self.root, self.rows_per_file = engine, root, rows_per_file
        self.cutoff = cutoff.astimezone(UTC)
        with engine.connect() as conn:
            self.bridges = list(conn.scalars(select(BridgeRow.id).order_by(BridgeRow.id)))
            checkpoints = {b: last for b, last in conn.execute(
                select(StatePosteriorRow.bridge_id, StatePosteriorRow.last_seq))}
            # Conditions that keep the passages the database still needs (module docstring).
            self._guards: dict[str, list[ColumnElement[bool]]] = {}
            for b in self.bridges:
                guards: list[ColumnElement[bool]] = []
                if b in checkpoints:
                    guards.append(or_(P.monitored.is_(False), P.seq <= checkpoints[b]))
                self._guards[b] = guards
            old = conn.scalar(select(func.count()).where(P.passed_at < self.cutoff)) or 0
            #: Passages to archive when the run starts, and older ones the guards keep.
            self.due = sum(conn.scalar(select(func.count()).where(
                P.bridge_id == b, P.passed_at < self.cutoff, *self._guards[b])) or 0
                for b in self.bridges)
            self.kept = old - self.due

    def run(self, dry_run: bool = False, report: Callable[[str], None] = lambda _: None,
            advance: Callable[[int], None] = lambda _: None) -> Summary:
        """Archive (``dry_run``: only report); ``report`` gets a line per file, ``advance``
        the passages of each file.

        Raises
        ------
        ArchiveError
            Another run holds the archive's lock, or a file fails verification.
        """
        summary = Summary(kept=self.kept)
        if dry_run:
            return self._work(dry_run, summary, report, advance)
        self.root.mkdir(parents=True, exist_ok=True)
        with (self.root / _LOCK).open("a") as lock:
            try:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError as exc:
                raise ArchiveError(f"another archive run holds {self.root / _LOCK}") from exc
            return self._work(dry_run, summary, report, advance)

    def _work(self, dry_run: bool, summary: Summary, say: Callable[[str], None],
              advance: Callable[[int], None]) -> Summary:
        for tmp in sorted(self.root.glob(_TMP_GLOB)):
            if not dry_run:
                tmp.unlink()
            summary.temporary_removed += 1
            say(f"{'would remove' if dry_run else 'removed'} the unfinished file {tmp}")
        pending: dict[str, set[int]] = {}
        for f in self._stored_files():
            if not dry_run:
                self._delete(f)
            pending.setdefault(f.bridge_id, set()).update(f.seqs)
            summary.completed_files += 1
            summary.completed_passages += len(f.seqs)
            advance(len(f.seqs))
            say(f"{'would delete' if dry_run else 'deleted'} {_passages(len(f.seqs))} archived "
                f"in {f.path} by an interrupted run")
        for bridge_id in self.bridges:
            for start, end in self._months(bridge_id):
                for rows, texts in self._chunks(bridge_id, start, end,
                                                pending.get(bridge_id, set())):
                    seqs = [r.seq for r in rows]
                    path = (self.root / bridge_id / f"{start:%Y-%m}"
                            / f"part-{seqs[0]}-{seqs[-1]}.parquet")
                    if dry_run:
                        size = ""
                    else:
                        self._write(path, rows, texts, bridge_id, f"{start:%Y-%m}")
                        self._delete(read_verified(path), content_sha256(seqs, texts))
                        size = f", {path.stat().st_size / 1e3:.1f} kB"
                    summary.files += 1
                    summary.passages += len(rows)
                    advance(len(rows))
                    say(f"{'would archive' if dry_run else 'archived'} {_passages(len(rows))} "
                        f"of {bridge_id} {start:%Y-%m} to {path}{size}")
        return summary

    def _stored_files(self) -> Iterator[ArchiveFile]:
        """Verified files whose passages are all still stored (an interrupted run)."""
        for path in sorted(self.root.glob("*/*/part-*-*.parquet")):
            name = _PART.fullmatch(path.name)
            if name is None:
                continue
            bridge_id = path.parent.parent.name
            with self.engine.connect() as conn:
                if not conn.scalar(select(func.count()).where(
                        P.bridge_id == bridge_id, P.seq.between(int(name[1]), int(name[2])))):
                    continue
            f = read_verified(path)
            with self.engine.connect() as conn:
                present = sum(conn.scalar(select(func.count()).where(
                    P.bridge_id == bridge_id, P.seq.in_(chunk))) or 0
                    for chunk in _batched(f.seqs))
            if present == len(f.seqs):
                yield f
            elif present:
                raise ArchiveError(f"{path}: {present} of its {len(f.seqs)} passages are still "
                                   "in the database; not touched (check both by hand)")

    def _months(self, bridge_id: str) -> Iterator[tuple[datetime, datetime]]:
        """``[start, end)`` of each month (cut at the cutoff) holding passages to archive."""
        after: datetime | None = None
        while True:
            cond = [P.bridge_id == bridge_id, P.passed_at < self.cutoff,
                    *self._guards[bridge_id]]
            if after is not None:
                cond.append(P.passed_at >= after)
            with self.engine.connect() as conn:
                first = conn.scalar(select(func.min(P.passed_at)).where(*cond))
            if first is None:
                return
            start = month_of(first)
            after = next_month(start)
            yield start, min(after, self.cutoff)

    def _chunks(self, bridge_id: str, start: datetime, end: datetime, skip: set[int]
                ) -> Iterator[tuple[list[Any], list[bytes]]]:
        """The month's passages to archive in seq order, ``rows_per_file`` at a time, with
        their answers' JSON (``skip``: seqs already in a file, for a dry run)."""
        last = 0
        while True:
            stmt = (select(passages_table)
                    .where(P.bridge_id == bridge_id, P.passed_at >= start, P.passed_at < end,
                           P.seq > last, *self._guards[bridge_id])
                    .order_by(P.seq).limit(self.rows_per_file))
            with self.engine.connect() as conn:
                rows = list(conn.execute(stmt))
                if not rows:
                    return
                last = rows[-1].seq
                rows = [r for r in rows if r.seq not in skip]
                texts = [answer_json(a) for a in answers(conn, rows)]
            if rows:
                yield rows, texts

    def _write(self, path: Path, rows: list[Any], texts: list[bytes], bridge_id: str,
               month: str) -> None:
        """Write one file under a temporary name, fsync it, rename it into place."""
        seqs = [r.seq for r in rows]
        meta = {"bridgesafe.archive": FORMAT, "bridgesafe.bridge_id": bridge_id,
                "bridgesafe.month": month, "bridgesafe.rows": str(len(rows)),
                "bridgesafe.first_seq": str(seqs[0]), "bridgesafe.last_seq": str(seqs[-1]),
                "bridgesafe.sha256": content_sha256(seqs, texts),
                "bridgesafe.checksum": "sha256 of the lines '<seq> <answer>\\n' in seq order"}
        by_name = dict(zip(rows[0]._fields, zip(*rows, strict=True), strict=True))
        columns: dict[str, Any] = {name: by_name[name] for name in SCHEMA.names if name in P}
        columns["governing_criterion"] = [criterion_name(c)
                                          for c in columns["governing_criterion"]]
        columns["answer"] = [t.decode() for t in texts]
        table = pa.Table.from_pydict(columns, schema=SCHEMA.with_metadata(meta))
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_name(f".{path.name}.tmp")
        with tmp.open("wb") as fh:
            pq.write_table(table, fh, compression="zstd")
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
        for directory in (path.parent, path.parent.parent, self.root):
            fd = os.open(directory, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)

    def _delete(self, f: ArchiveFile, stored: str | None = None) -> None:
        """Delete exactly the passages of the verified file ``f``, in one transaction, after
        checking that the stored rows give the file's checksum.

        ``stored`` is the checksum of the rows this run read and wrote to ``f``; stored
        passages are never updated, so the transaction then only checks that all of them are
        still there. Without it (a file of an earlier run) the rows are read and checked.

        Raises
        ------
        ArchiveError
            The stored rows are not all there, or differ from the file.
        """
        with self.engine.begin() as conn:
            if stored is None:
                rows = sorted((row for chunk in _batched(f.seqs)
                               for row in conn.execute(select(passages_table).where(
                                   P.bridge_id == f.bridge_id, P.seq.in_(chunk)))),
                              key=lambda r: r.seq)
                stored = content_sha256([r.seq for r in rows],
                                        [answer_json(a) for a in answers(conn, rows)])
                present = len(rows)
            else:
                present = sum(conn.scalar(select(func.count()).where(
                    P.bridge_id == f.bridge_id, P.seq.in_(chunk))) or 0
                    for chunk in _batched(f.seqs))
            if present != len(f.seqs) or stored != f.sha256:
                raise ArchiveError(f"{f.path}: its content differs from the {present} "
                                   "stored passages of its seqs; nothing deleted")
            for chunk in _batched(f.seqs):
                conn.execute(delete(passages_table).where(P.bridge_id == f.bridge_id,
                                                          P.seq.in_(chunk)))
