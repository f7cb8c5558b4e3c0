"""Several worker processes on one PostgreSQL database: ``serve --workers 2`` on one port and
a third process on another. Concurrent posts through all of them lose and duplicate no passage
(idempotency keys raced across processes included); an activation and a PATCH made through one
process are served by every worker within 2 s."""

from __future__ import annotations

import itertools
import signal
import threading
import time
from collections.abc import Callable
from pathlib import Path

import httpx
import pytest

from tests.app.conftest import ADMIN, new_database_url
from tests.app.modelfactory import build_model
from tests.app.test_e2e_uvicorn import free_port, launch_server, wait_ready

#: Longest time a change made through one worker may take to be served by every worker, s.
FOLLOW_WITHIN_S = 2.0
BODY = {"bridge_id": "paper-23m", "speed_kmh": 280.0}


def _followed(check: Callable[[], bool], changed_at: float) -> float:
    """Seconds from ``changed_at`` until ``check()`` first held; from ``FOLLOW_WITHIN_S``
    after the change on, it holds on 6 reads in a row (each may hit any worker)."""
    first = None
    while time.monotonic() < changed_at + FOLLOW_WITHIN_S:
        if check():
            first = first or time.monotonic() - changed_at
        time.sleep(0.05)
    assert all(check() for _ in range(6)), f"not served everywhere {FOLLOW_WITHIN_S} s after"
    assert first is not None
    return first


def _stored_ids(http: httpx.Client) -> list[str]:
    ids: list[str] = []
    cursor = None
    while True:
        page = http.get("/v1/passages", params={"limit": 1000, **(
            {"cursor": cursor} if cursor else {})}).json()
        ids += [p["id"] for p in page["items"]]
        cursor = page["next_cursor"]
        if cursor is None:
            return ids


@pytest.mark.timeout(900)  # three processes start on the shared 2 cores
def test_workers_share_one_postgresql_database(
    request: pytest.FixtureRequest, tmp_path: Path, models_dir: Path
) -> None:
    build_model(models_dir, "paper-23m", "2", n_outputs=2, seed=5)
    url = new_database_url(request, "postgresql", tmp_path)
    ports = free_port(), free_port()
    # started together (they take turns at the start-up lock), each then waited for
    procs = [launch_server(tmp_path, models_dir, ports[0], url, workers=2),
             launch_server(tmp_path, models_dir, ports[1], url)]
    bases = [f"http://127.0.0.1:{p}" for p in ports]
    try:
        for proc, port in zip(procs, ports, strict=True):
            wait_ready(proc, port)
        answers: list[tuple[str | None, int, str]] = []
        lock = threading.Lock()

        def post(base: str, keys: list[str | None]) -> None:
            with httpx.Client(base_url=base, timeout=30) as http:
                for key in keys:
                    body = {**BODY, **({"client_passage_id": key} if key else {})}
                    resp = http.post("/v1/passages", json=body)
                    with lock:
                        answers.append((key, resp.status_code, resp.json().get("id")))

        keyed = [f"k{i}" for i in range(60)]
        plain: list[str | None] = [None] * 40
        # every key is raced by two clients on different processes; plain posts beside them
        threads = [threading.Thread(target=post, args=(base, keys))
                   for base, keys in itertools.product(bases * 2, [keyed, plain])]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
        assert len(answers) == 4 * (60 + 40)
        bad = [a for a in answers if a[1] not in (200, 201)]
        assert not bad, bad[:5]
        by_key: dict[str, set[str]] = {}
        for key, _status, passage_id in answers:
            if key is not None:
                by_key.setdefault(key, set()).add(passage_id)
        assert all(len(ids) == 1 for ids in by_key.values()), "one passage per key"
        created = sum(1 for key, status, _ in answers if key is not None and status == 201)
        assert created == 60, f"{created} keyed passages created for 60 keys"
        plain_ids = {pid for key, _, pid in answers if key is None}
        expected = plain_ids | {pid for ids in by_key.values() for pid in ids}
        assert len(expected) == 60 + 4 * 40
        with httpx.Client(base_url=bases[1], timeout=30) as http:
            stored = _stored_ids(http)
        assert len(stored) == len(set(stored)) == len(expected), "no passage duplicated"
        assert set(stored) == expected, "no acknowledged passage lost"

        with httpx.Client(base_url=bases[1], timeout=30) as via_b, \
                httpx.Client(base_url=bases[0], timeout=30) as via_a:
            assert via_a.post("/v1/passages", json=BODY).json()["model_version"] == "2"
            resp = via_b.post("/v1/bridges/paper-23m/models/1/activate", headers=ADMIN)
            assert resp.status_code == 200, resp.text
            changed = time.monotonic()
            took = [_followed(lambda: via_a.post("/v1/passages", json=BODY).json()[
                "model_version"] == "1", changed)]
            assert next(m for m in via_a.get("/v1/bridges/paper-23m/models").json()
                        if m["active"])["version"] == "1"
            resp = via_b.patch("/v1/bridges/paper-23m", headers=ADMIN,
                               json={"name": "renamed through B", "damping_ratio": 0.025})
            assert resp.status_code == 200, resp.text
            changed = time.monotonic()
            took.append(_followed(lambda: via_a.get("/v1/bridges/paper-23m").json()[
                "name"] == "renamed through B", changed))
            paper = via_a.get("/v1/bridges/paper-23m").json()
            created = via_a.post("/v1/bridges", headers=ADMIN, json={
                **{k: paper[k] for k in ("span_m", "elastic_modulus_pa", "damping_ratio")},
                "id": "second", "name": "created through A"})
            assert created.status_code == 201, created.text
            changed = time.monotonic()
            took.append(_followed(lambda: via_b.get("/v1/bridges/second").status_code == 200,
                                  changed))
        print("first served by the other process after (s):", [round(t, 2) for t in took])
    finally:
        for proc in procs:
            proc.send_signal(signal.SIGTERM)
        for proc in procs:
            proc.wait(timeout=30)
