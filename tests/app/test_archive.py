"""``python -m app.cli archive``: passages stored through the API moved to verified Parquet
files per bridge and month, deleted only after verification, and a run killed (SIGKILL) at
many points and run again loses and duplicates nothing."""

from __future__ import annotations

import fcntl
import json
import os
import random
import signal
import subprocess
import sys
import time
from collections import Counter
from collections.abc import Callable
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from fastapi.testclient import TestClient
from sqlalchemy import select

from app import cli
from app.archive import SCHEMA, content_sha256
from app.db import make_engine
from app.main import create_app
from app.orm import passages_table, response_column
from app.passage_codec import answer_json
from app.settings import Settings, get_settings
from app.vocab import OUTPUT_NAMES
from tests.app.conftest import SHIPPED_MODELS

REPO = Path(__file__).resolve().parents[2]
BRIDGE = "paper-23m"
#: Months of the old passages; the cutoff of most tests is the start of the last one.
MONTHS = ("2026-01", "2026-02", "2026-03", "2026-04")
BEFORE = "2026-04-01"
FUTURE = "2099-01-01T00:00:00Z"
STREAM = SHIPPED_MODELS / BRIDGE / "streams" / "healthy-n200-seed401.jsonl"


def _passages(months: tuple[str, ...], per_month: int) -> list[dict[str, Any]]:
    """Requests spread over ``months``, interleaved (so a month's seqs are not contiguous)."""
    return [{"bridge_id": BRIDGE, "speed_kmh": 250.0 + i,
             "passed_at": f"{months[i % len(months)]}-{1 + i // len(months):02d}T08:00:00Z"}
            for i in range(per_month * len(months))]


def _store(client: TestClient, requests: list[dict[str, Any]]) -> dict[str, bytes]:
    """POST the requests as one batch, then one passage of 2099 (the newest stored, after
    every cutoff); returns the body of GET /v1/passages/{id} of each passage of the batch."""
    resp = client.post("/v1/passages/batch", json={"passages": requests})
    assert resp.status_code == 201, resp.text
    assert client.post("/v1/passages", json={**requests[0], "passed_at": FUTURE,
                                             "client_passage_id": None}).status_code == 201
    return {p["id"]: client.get(f"/v1/passages/{p['id']}").content
            for p in resp.json()["passages"]}


def _archive(monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str],
             settings: Settings, root: Path, *args: str, **env: str) -> tuple[int, str, str]:
    """``archive`` in this process on ``settings``' database into ``root``; exit code,
    stdout and stderr."""
    monkeypatch.setenv("DATABASE_URL", settings.database_url)
    monkeypatch.setenv("ARCHIVE_DIR", str(root))
    monkeypatch.delenv("PASSAGE_RETENTION_DAYS", raising=False)
    for name, value in env.items():
        monkeypatch.setenv(name, value)
    get_settings.cache_clear()
    try:
        code = cli.main(["archive", *args])
    except SystemExit as exc:  # argparse's exit
        code = int(exc.code or 0)
    finally:
        get_settings.cache_clear()
    out, err = capsys.readouterr()
    return code, out, err


def _files(root: Path) -> list[Path]:
    return sorted(root.glob("*/*/part-*.parquet"))


def _archived(root: Path) -> Counter[str]:
    """How many archive files hold each passage id."""
    return Counter(i for f in _files(root) for i in pq.read_table(f, columns=["id"])
                   .column("id").to_pylist())


def _stored_ids(url: str) -> set[str]:
    engine = make_engine(url)
    try:
        with engine.connect() as conn:
            return set(conn.scalars(select(passages_table.c.id)))
    finally:
        engine.dispose()


def _time(text: str) -> datetime:
    return datetime.fromisoformat(text.replace("Z", "+00:00"))


def test_old_passages_move_to_verified_month_files_equal_to_the_api_answers(
    make_settings: Callable[..., Settings], tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    settings = make_settings()
    root = tmp_path / "archive"
    with TestClient(create_app(settings)) as client:
        served = _store(client, _passages(MONTHS, 6))
        code, out, err = _archive(monkeypatch, capsys, settings, root, "--before", BEFORE,
                                  "--rows-per-file", "4")
        assert code == 0, err
        old = {i for i, body in served.items()
               if _time(json.loads(body)["passed_at"]) < _time(BEFORE + "T00:00:00Z")}
        assert len(old) == 18
        for passage_id in old:
            resp = client.get(f"/v1/passages/{passage_id}")
            assert resp.status_code == 404
        kept = set(served) - old
        assert all(client.get(f"/v1/passages/{i}").content == served[i] for i in kept)

    files = _files(root)
    # 6 passages a month, 4 a file: two files for each of the three months.
    assert [f.relative_to(root).parts[:2] for f in files] == [
        (BRIDGE, m) for m in MONTHS[:3] for _ in range(2)]
    assert out.count("archived ") == 6 + 1 and "archived 18 passages in 6 files" in out
    in_files: dict[str, bytes] = {}
    for f in files:
        table = pq.read_table(f)
        assert table.schema.remove_metadata() == SCHEMA
        assert table.schema.field("passed_at").type == pa.timestamp("us", tz="UTC")
        meta = pq.read_metadata(f).metadata
        texts = [a.encode() for a in table.column("answer").to_pylist()]
        seqs = table.column("seq").to_pylist()
        assert seqs == sorted(seqs) and f.name == f"part-{seqs[0]}-{seqs[-1]}.parquet"
        assert meta[b"bridgesafe.rows"] == str(len(seqs)).encode()
        assert meta[b"bridgesafe.sha256"] == content_sha256(seqs, texts).encode()
        for row, text in zip(table.to_pylist(), texts, strict=True):
            answer = json.loads(text)
            in_files[row["id"]] = text
            assert f"{row['passed_at']:%Y-%m}" == f.parent.name
            assert row["passed_at"] == _time(answer["passed_at"])
            assert row["created_at"] == _time(answer["created_at"])
            for key in ("id", "bridge_id", "verdict", "governing_criterion", "max_utilisation",
                        "model_version", "client_passage_id", "in_domain", "monitored"):
                assert row[key] == answer[key], key
            assert {k: row[k] for k in answer["inputs"]} == answer["inputs"]
            by_name = {r["name"]: r for r in answer["responses"]}
            for name in OUTPUT_NAMES:
                r = by_name.get(name, {})
                for kind, key in (("value", "value"), ("characteristic", "characteristic_value"),
                                  ("utilisation", "utilisation"), ("measured", "measured")):
                    assert row[response_column(name, kind)] == r.get(key), (name, kind)
    assert in_files == {i: served[i] for i in old}, "answer column byte-identical to GET"
    assert _stored_ids(settings.database_url) == set(served) - old | _newest(settings)
    # As docs/service.md reads an archive back: one table of every file of the bridge.
    assert sorted(pq.read_table(root / BRIDGE).column("id").to_pylist()) == sorted(old)

    mtimes = {f: f.stat().st_mtime_ns for f in files}
    code, out, err = _archive(monkeypatch, capsys, settings, root, "--before", BEFORE)
    assert code == 0, err
    assert out.startswith("archived 0 passages in 0 files")
    assert {f: f.stat().st_mtime_ns for f in _files(root)} == mtimes, "a re-run is a no-op"


def _newest(settings: Settings) -> set[str]:
    """Id of the passage stored last (posted after the batch, passed in 2099)."""
    engine = make_engine(settings.database_url)
    try:
        with engine.connect() as conn:
            return {conn.scalars(select(passages_table.c.id)
                                 .order_by(passages_table.c.seq.desc()).limit(1)).one()}
    finally:
        engine.dispose()


def test_a_file_that_fails_verification_deletes_nothing(
    make_settings: Callable[..., Settings], tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    settings = make_settings()
    root = tmp_path / "archive"
    with TestClient(create_app(settings)) as client:
        served = _store(client, _passages(MONTHS[:1], 3))
    engine = make_engine(settings.database_url)
    with engine.connect() as conn:
        rows = list(conn.execute(select(passages_table.c.seq, passages_table.c.id)
                                 .where(passages_table.c.id.in_(served))
                                 .order_by(passages_table.c.seq)))
    engine.dispose()
    seqs = [r.seq for r in rows]
    path = root / BRIDGE / MONTHS[0] / f"part-{seqs[0]}-{seqs[-1]}.parquet"
    path.parent.mkdir(parents=True)
    stored = set(served) | _newest(settings)

    path.write_bytes(b"PAR1 not a parquet file")
    code, _, err = _archive(monkeypatch, capsys, settings, root, "--before", BEFORE)
    assert code == 1 and f"archive failed: {path}: unreadable" in err
    assert _stored_ids(settings.database_url) == stored

    # Self-consistent (its checksum matches its rows) but not what the database holds.
    texts = [answer_json({**json.loads(served[r.id]), "verdict": "fail"}) for r in rows]
    meta = {"bridgesafe.archive": "1", "bridgesafe.bridge_id": BRIDGE,
            "bridgesafe.rows": str(len(rows)), "bridgesafe.sha256": content_sha256(seqs, texts)}
    pq.write_table(pa.table({"seq": seqs, "id": [r.id for r in rows],
                             "answer": [t.decode() for t in texts]}).replace_schema_metadata(
                                 meta), path)
    code, _, err = _archive(monkeypatch, capsys, settings, root, "--before", BEFORE)
    assert code == 1 and "differs from the 3 stored passages" in err and "nothing deleted" in err
    assert _stored_ids(settings.database_url) == stored

    path.unlink()
    code, out, err = _archive(monkeypatch, capsys, settings, root, "--before", BEFORE)
    assert code == 0, err
    assert _archived(root) == Counter(list(served)) and _stored_ids(settings.database_url) == (
        stored - set(served))


def test_measured_passages_stay_until_the_learnt_state_holds_them(
    make_settings: Callable[..., Settings], tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    """Measured passages after the learnt state's checkpoint are replayed at start-up: they
    are kept until the checkpoint (at shutdown here) holds them; the state counts each once."""
    settings = make_settings()
    root = tmp_path / "archive"
    measured = [{**json.loads(line), "passed_at": f"2026-01-01T{i:02d}:00:00Z"}
                for i, line in enumerate(STREAM.read_text().splitlines()[:5])]
    with TestClient(create_app(settings)) as client:
        _store(client, _passages(MONTHS[:1], 3) + measured)
        code, out, err = _archive(monkeypatch, capsys, settings, root, "--before", BEFORE)
        assert code == 0, err
        assert "archived 3 passages in 1 file " in out and "5 older passages kept" in out
        assert client.get(f"/v1/bridges/{BRIDGE}/state").json()["n_passages"] == 5
    code, out, err = _archive(monkeypatch, capsys, settings, root, "--before", BEFORE)
    assert code == 0, err
    assert "archived 5 passages in 1 file " in out and "kept" not in out
    with TestClient(create_app(settings)) as client:
        assert client.get(f"/v1/bridges/{BRIDGE}/state").json()["n_passages"] == 5
    assert sum(_archived(root).values()) == 8


def test_retention_setting_arguments_and_lock(
    make_settings: Callable[..., Settings], tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str],
) -> None:
    settings = make_settings()
    root = tmp_path / "archive"
    now = datetime.now(UTC)
    times = {"old": now - timedelta(days=400), "recent": now - timedelta(days=10)}
    with TestClient(create_app(settings)) as client:
        ids = {k: client.post("/v1/passages", json={
            "bridge_id": BRIDGE, "speed_kmh": 300.0,
            "passed_at": t.isoformat()}).json()["id"] for k, t in times.items()}
        client.post("/v1/passages", json={"bridge_id": BRIDGE, "speed_kmh": 300.0})

    code, _, err = _archive(monkeypatch, capsys, settings, root)
    assert code == 2 and "PASSAGE_RETENTION_DAYS is unset" in err
    code, _, err = _archive(monkeypatch, capsys, settings, root, "--before", "last week")
    assert code == 2 and "not an ISO 8601 date or time: 'last week'" in err
    code, _, err = _archive(monkeypatch, capsys, settings, root, PASSAGE_RETENTION_DAYS="0")
    assert code == 2 and "invalid settings" in err and "passage_retention_days" in err
    code, _, err = _archive(monkeypatch, capsys, settings.model_copy(update={
        "database_url": f"sqlite:///{tmp_path / 'none.db'}"}), root, "--before", BEFORE)
    assert code == 1 and "no database file" in err and not (tmp_path / "none.db").exists()

    code, out, err = _archive(monkeypatch, capsys, settings, root, "--dry-run",
                              PASSAGE_RETENTION_DAYS="100")
    assert code == 0, err
    assert "would archive 1 passage in 1 file " in out and not root.exists()

    root.mkdir()
    with (root / ".archive.lock").open("a") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        code, _, err = _archive(monkeypatch, capsys, settings, root,
                                PASSAGE_RETENTION_DAYS="100")
        assert code == 1 and "another archive run holds" in err
    code, out, err = _archive(monkeypatch, capsys, settings, root, PASSAGE_RETENTION_DAYS="100")
    assert code == 0, err
    assert set(_archived(root)) == {ids["old"]}
    assert ids["recent"] in _stored_ids(settings.database_url)


def _invariant(root: Path, url: str, everything: set[str]) -> None:
    counts = _archived(root)
    assert max(counts.values(), default=1) == 1, "no passage in two files"
    assert set(counts) | _stored_ids(url) == everything, "no passage lost"


def _kill_subprocess(argv: list[str], env: dict[str, str], lines: int,
                     rng: random.Random) -> bool:
    """Run ``python -m app.cli *argv``; SIGKILL it right after its ``lines``-th output line
    plus 0-30 ms. Returns whether it exited 0 before that."""
    proc = subprocess.Popen([sys.executable, "-m", "app.cli", *argv], cwd=env["ARCHIVE_DIR"],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    assert proc.stdout is not None
    for _ in range(lines):
        if not proc.stdout.readline():
            break
    else:
        time.sleep(rng.uniform(0.0, 0.03))
        proc.send_signal(signal.SIGKILL)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode in (0, -signal.SIGKILL), err.decode()
    return proc.returncode == 0


def _kill_fork(argv: list[str], env: dict[str, str], lines: int, rng: random.Random) -> bool:
    """Like :func:`_kill_subprocess` for the same ``app.cli.main`` run in a process forked
    from this one (its imports done: a run takes 0.1 s instead of seconds of imports); its
    stderr goes to ``ARCHIVE_DIR/../fork-stderr.txt``."""
    log = Path(env["ARCHIVE_DIR"]).parent / "fork-stderr.txt"
    read, write = os.pipe()
    pid = os.fork()
    if pid == 0:  # the child: the command, its stdout to the pipe; never returns
        code = 70
        try:
            os.close(read)
            os.environ.update(env)
            sys.stdout = os.fdopen(write, "w", buffering=1)
            sys.stderr = log.open("w")  # the child ends with _exit, never closing it
            get_settings.cache_clear()
            code = cli.main(argv)
        finally:
            os._exit(code)
    os.close(write)
    with os.fdopen(read) as out:
        for _ in range(lines):
            if not out.readline():
                break
        else:
            time.sleep(rng.uniform(0.0, 0.03))
            os.kill(pid, signal.SIGKILL)
    _, status = os.waitpid(pid, 0)
    killed = os.WIFSIGNALED(status) and os.WTERMSIG(status) == signal.SIGKILL
    assert killed or os.WEXITSTATUS(status) == 0, f"exit status {status}: {log.read_text()}"
    return not killed


def test_a_run_killed_at_any_point_and_run_again_loses_and_duplicates_nothing(
    make_settings: Callable[..., Settings], tmp_path: Path, backend: str,
) -> None:
    """A real ``python -m app.cli archive`` SIGKILLed after its first files (on SQLite; its
    imports take seconds), then the same command in forked processes SIGKILLed at random
    points (both backends: to PostgreSQL a killed client is a dropped connection either way),
    each time checked, then run to the end."""
    settings = make_settings()
    root = tmp_path / "archive"
    root.mkdir()
    with TestClient(create_app(settings)) as client:
        served = _store(client, _passages(MONTHS, 10))
    everything = set(served) | _newest(settings)
    url = settings.database_url
    env = {**os.environ, "DATABASE_URL": url, "ARCHIVE_DIR": str(root)}
    env.pop("PASSAGE_RETENTION_DAYS", None)
    argv = ["archive", "--before", "2027-01-01", "--rows-per-file", "3"]
    rng = random.Random(14)
    if backend == "sqlite":
        assert not _kill_subprocess(argv, env, 1 + rng.randrange(2), rng), "killed in time"
        _invariant(root, url, everything)
    for _ in range(6):  # after 0 to 2 lines (files written, or leftovers handled) + 0-30 ms
        if _kill_fork(argv, env, rng.randrange(3), rng):
            break
        _invariant(root, url, everything)
    else:
        assert _kill_fork(argv, env, 10**6, rng), "a run left alone completes"
    assert _archived(root) == Counter(list(served)), "every old passage in exactly one file"
    assert _stored_ids(url) == everything - set(served)
    assert not list(root.glob("*/*/.*.tmp")), "unfinished files removed"
    in_files = {i: a.encode() for f in _files(root)
                for i, a in zip(*pq.read_table(f, columns=["id", "answer"]).to_pydict()
                                .values(), strict=True)}
    assert in_files == served


def test_no_seq_is_handed_out_twice(
    make_settings: Callable[..., Settings], tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
    capsys: pytest.CaptureFixture[str], backend: str,
) -> None:
    """A passage stored after the archive deleted the newest ones gets a seq above every
    archived one (SQLite would hand out a deleted highest rowid again without AUTOINCREMENT,
    migration 0007)."""
    settings = make_settings()
    root = tmp_path / "archive"
    with TestClient(create_app(settings)) as client:
        resp = client.post("/v1/passages/batch", json={"passages": _passages(MONTHS[:1], 4)})
        assert resp.status_code == 201, resp.text
        code, out, err = _archive(monkeypatch, capsys, settings, root, "--before", "2030-01-01")
        assert code == 0, err
        assert "archived 4 passages in 1 file " in out and "kept" not in out
        assert _stored_ids(settings.database_url) == set()
        new = client.post("/v1/passages", json={"bridge_id": BRIDGE, "speed_kmh": 300.0})
        assert new.status_code == 201
    archived = [s for f in _files(root) for s in pq.read_table(f).column("seq").to_pylist()]
    engine = make_engine(settings.database_url)
    with engine.connect() as conn:
        seq = conn.scalar(select(passages_table.c.seq)
                          .where(passages_table.c.id == new.json()["id"]))
    engine.dispose()
    assert seq is not None and seq > max(archived) and seq == 5
