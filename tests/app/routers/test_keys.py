"""/admin/keys: create (shown once, stored hashed), list, revoke; scopes on real requests."""

from __future__ import annotations

import hashlib
import logging
from collections.abc import Callable
from pathlib import Path

import pytest
from fastapi.testclient import TestClient
from sqlalchemy import create_engine, text

from app.main import create_app
from app.settings import Settings
from tests.app.conftest import ADMIN

KEYS = "/admin/keys"
PASSAGE = {"bridge_id": "paper-23m", "speed_kmh": 300}


def new_key(client: TestClient, *scopes: str, name: str = "station-12") -> dict[str, object]:
    resp = client.post(KEYS, json={"name": name, "scopes": list(scopes)}, headers=ADMIN)
    assert resp.status_code == 201, resp.text
    body: dict[str, object] = resp.json()
    assert resp.headers["Location"] == f"{KEYS}/{body['id']}"
    return body


def as_key(body: dict[str, object]) -> dict[str, str]:
    return {"X-API-Key": str(body["key"])}


def test_ingest_key_posts_but_cannot_read_then_revoked_at_once(
    make_settings: Callable[..., Settings],
) -> None:
    with TestClient(create_app(make_settings(require_api_keys=True))) as c:
        created = new_key(c, "ingest")
        assert str(created["key"]).startswith("bsk_")
        assert created["scopes"] == ["ingest"] and created["revoked_at"] is None
        assert str(created["key"]).startswith(str(created["prefix"]))

        assert c.post("/v1/passages", json=PASSAGE, headers=as_key(created)).status_code == 201
        read = c.get("/v1/passages", headers=as_key(created))
        assert read.status_code == 403
        assert read.json()["error"] == "forbidden"
        assert "'read'" in read.json()["detail"]

        assert c.delete(f"{KEYS}/{created['id']}", headers=ADMIN).status_code == 204
        refused = c.post("/v1/passages", json=PASSAGE, headers=as_key(created))
        assert refused.status_code == 401
        assert (refused.json()["error"], refused.json()["detail"]) == (
            "unauthorized", "X-API-Key revoked")
        assert c.delete(f"{KEYS}/{created['id']}", headers=ADMIN).status_code == 204, "idempotent"
        assert c.delete(f"{KEYS}/{'0' * 32}", headers=ADMIN).status_code == 404


def test_listing_shows_no_secret(client: TestClient) -> None:
    created = new_key(client, "read", "ingest", "read")
    assert created["scopes"] == ["ingest", "read"], "each scope once, in a fixed order"
    client.delete(f"{KEYS}/{created['id']}", headers=ADMIN)
    listed = client.get(KEYS, headers=ADMIN)
    assert listed.status_code == 200
    (item,) = listed.json()
    assert set(item) == {"id", "name", "prefix", "scopes", "created_at", "revoked_at"}
    assert item["revoked_at"].endswith("Z") and item["created_at"].endswith("Z")
    assert str(created["key"]) not in listed.text


@pytest.mark.parametrize("backend", ["sqlite"])
def test_stored_row_holds_only_the_hash(make_settings: Callable[..., Settings],
                                        database_url: str) -> None:
    with TestClient(create_app(make_settings())) as c:
        created = new_key(c, "read")
        key = str(created["key"])
        assert c.get("/v1/bridges", headers=as_key(created)).status_code == 200
    db_dir = Path(database_url.removeprefix("sqlite:///")).parent
    stored = b"".join(f.read_bytes() for f in sorted(db_dir.iterdir()))  # the file, WAL and all
    assert hashlib.sha256(key.encode()).hexdigest().encode() in stored
    assert key.encode() not in stored
    assert key[len("bsk_") + 8:].encode() not in stored, "not even the part after the prefix"


def test_row_has_no_plaintext_column(make_settings: Callable[..., Settings],
                                     database_url: str) -> None:
    with TestClient(create_app(make_settings())) as c:
        key = str(new_key(c, "ingest")["key"])
    engine = create_engine(database_url)
    with engine.connect() as conn:
        (row,) = conn.execute(text("SELECT * FROM api_keys")).mappings().all()
    engine.dispose()
    assert all(key not in str(value) for value in row.values())
    assert row["key_sha256"] == hashlib.sha256(key.encode()).hexdigest()


def test_revocation_reaches_every_process_at_once(make_settings: Callable[..., Settings]) -> None:
    """Two apps on one database stand for two workers: revoke through one, the other refuses
    the key on its very next request (the key is looked up per request, no cache)."""
    settings = make_settings(require_api_keys=True)
    with TestClient(create_app(settings)) as one, TestClient(create_app(settings)) as two:
        created = new_key(one, "read")
        assert two.get("/v1/bridges", headers=as_key(created)).status_code == 200
        assert one.delete(f"{KEYS}/{created['id']}", headers=ADMIN).status_code == 204
        assert two.get("/v1/bridges", headers=as_key(created)).status_code == 401


def test_admin_key_manages_keys_and_implies_every_scope(
    make_settings: Callable[..., Settings],
) -> None:
    with TestClient(create_app(make_settings(require_api_keys=True))) as c:
        admin = as_key(new_key(c, "admin", name="ops"))
        assert c.post("/v1/passages", json=PASSAGE, headers=admin).status_code == 201
        assert c.get("/v1/passages", headers=admin).status_code == 200
        assert c.get(KEYS, headers=admin).status_code == 200
        reader = new_key(c, "read")
        assert c.delete(f"{KEYS}/{reader['id']}", headers=admin).status_code == 204
        resp = c.post(KEYS, json={"name": "x", "scopes": ["read"]}, headers=as_key(reader))
        assert resp.status_code == 401
        read_only = as_key(new_key(c, "read"))
        resp = c.post(KEYS, json={"name": "x", "scopes": ["admin"]}, headers=read_only)
        assert resp.status_code == 403, "a read key cannot mint an admin key"


@pytest.mark.parametrize("body, field", [
    ({"name": "x", "scopes": []}, "scopes"),
    ({"name": "x", "scopes": ["write"]}, "scopes.0"),
    ({"name": "x", "scopes": "read"}, "scopes"),
    ({"name": "", "scopes": ["read"]}, "name"),
    ({"name": "a\nb", "scopes": ["read"]}, "name"),
    ({"name": "x", "scopes": ["read"], "key": "bsk_mine"}, "key"),
])
def test_create_names_the_bad_field(client: TestClient, body: dict[str, object],
                                    field: str) -> None:
    resp = client.post(KEYS, json=body, headers=ADMIN)
    assert resp.status_code == 422
    assert field in [f["field"] for f in resp.json()["fields"]]


def test_create_and_revoke_are_audited_without_the_key(
    client: TestClient, caplog: pytest.LogCaptureFixture
) -> None:
    with caplog.at_level(logging.INFO, logger="bridgesafe.audit"):
        created = new_key(client, "ingest", name="station-7")
        client.delete(f"{KEYS}/{created['id']}", headers=ADMIN)
        client.delete(f"{KEYS}/{created['id']}", headers=ADMIN)
    audits = [r.audit for r in caplog.records if hasattr(r, "audit")]  # type: ignore[attr-defined]
    keyed = [a for a in audits if a["event"].startswith("key.")]
    assert keyed == [
        {"event": "key.created", "id": created["id"], "name": "station-7", "scopes": ["ingest"]},
        {"event": "key.revoked", "id": created["id"], "name": "station-7", "scopes": ["ingest"]},
    ]
    assert str(created["key"]) not in caplog.text
