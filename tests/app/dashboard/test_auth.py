"""Who may read the dashboard (no browser needed): the ``read`` scope where keys are required,
the key kept in an HttpOnly, SameSite=Strict cookie for /dashboard only, never shown."""

from __future__ import annotations

from collections.abc import Callable, Iterator

import pytest
from fastapi.testclient import TestClient

from app.dashboard.auth import COOKIE
from app.main import create_app
from app.settings import Settings
from tests.app.conftest import ADMIN, ADMIN_KEY

PAGES = ["/dashboard", "/dashboard/bridges/paper-23m", "/dashboard/models", "/dashboard/query"]


@pytest.fixture
def closed(make_settings: Callable[..., Settings]) -> Iterator[TestClient]:
    """The app with REQUIRE_API_KEYS true."""
    with TestClient(create_app(make_settings(require_api_keys=True)),
                    follow_redirects=False) as client:
        yield client


def _key(client: TestClient, *scopes: str) -> tuple[str, str]:
    answer = client.post("/admin/keys", headers=ADMIN,
                         json={"name": "-".join(scopes), "scopes": list(scopes)})
    assert answer.status_code == 201
    return answer.json()["id"], answer.json()["key"]


def _login(client: TestClient, key: str, next_path: str = "/dashboard"):  # type: ignore[no-untyped-def]
    return client.post("/dashboard/login", content=f"key={key}&next={next_path}",
                       headers={"Content-Type": "application/x-www-form-urlencoded"})


def test_open_mode_pages_need_no_key(client: TestClient) -> None:
    for path in PAGES:
        answer = client.get(path)
        assert answer.status_code == 200, path
        assert "script-src 'self'" in answer.headers["content-security-policy"]


def test_without_a_key_the_pages_send_to_the_login_form(closed: TestClient) -> None:
    answer = closed.get("/dashboard/bridges/paper-23m", params={"range": "24h"})
    assert answer.status_code == 303
    assert answer.headers["location"] == (
        "/dashboard/login?next=%2Fdashboard%2Fbridges%2Fpaper-23m%3Frange%3D24h")
    # what a script fetches answers 401, not a redirect
    assert closed.get("/dashboard/jobs.json").status_code == 401
    assert closed.get("/dashboard/bridges/paper-23m/fragment/reliability").status_code == 401
    # the login form and its assets are open
    assert closed.get("/dashboard/login").status_code == 200
    assert closed.get("/dashboard/static/dashboard.css").status_code == 200


def test_a_read_key_logs_in_with_a_strict_http_only_cookie_never_shown(
        closed: TestClient) -> None:
    _, key = _key(closed, "read")
    answer = _login(closed, key, "/dashboard/models")
    assert answer.status_code == 303 and answer.headers["location"] == "/dashboard/models"
    cookie = answer.headers["set-cookie"]
    assert cookie.startswith(f"{COOKIE}=")
    for attribute in ("HttpOnly", "SameSite=strict", "Path=/dashboard"):
        assert attribute.lower() in cookie.lower()
    for path in PAGES:
        page = closed.get(path)
        assert page.status_code == 200, path
        assert key not in page.text and ADMIN_KEY not in page.text
    # the cookie is for the dashboard only: the API still wants X-API-Key
    assert closed.get("/v1/bridges", cookies={COOKIE: key}).status_code == 401


def test_keys_that_may_not_read_are_refused(closed: TestClient) -> None:
    _, ingest = _key(closed, "ingest")
    answer = _login(closed, ingest)
    assert answer.status_code == 401 and "set-cookie" not in answer.headers
    assert "lacks the &#39;read&#39; scope" in answer.text and ingest not in answer.text
    assert _login(closed, "not-a-key").status_code == 401
    # an ingest key sent by a script: 403 page
    assert closed.get("/dashboard", headers={"X-API-Key": ingest}).status_code == 403


def test_a_revoked_key_is_forgotten(closed: TestClient) -> None:
    key_id, key = _key(closed, "read")
    assert _login(closed, key).status_code == 303
    assert closed.get("/dashboard").status_code == 200
    assert closed.delete(f"/admin/keys/{key_id}", headers=ADMIN).status_code == 204
    answer = closed.get("/dashboard")
    assert answer.status_code == 303 and answer.headers["location"].startswith(
        "/dashboard/login")
    assert f'{COOKIE}=""' in answer.headers["set-cookie"]  # deleted


def test_login_never_redirects_off_the_dashboard(closed: TestClient) -> None:
    _, key = _key(closed, "read")
    for target in ("https://evil.example/", "//evil.example/dashboard", "/v1/bridges"):
        assert _login(closed, key, target).headers["location"] == "/dashboard"


def test_a_login_posted_from_another_site_is_refused(closed: TestClient) -> None:
    _, key = _key(closed, "read")
    answer = closed.post("/dashboard/login", content=f"key={key}&next=/dashboard", headers={
        "Content-Type": "application/x-www-form-urlencoded", "Origin": "https://evil.example"})
    assert answer.status_code == 403 and "set-cookie" not in answer.headers
    opaque = closed.post("/dashboard/login", content=f"key={key}", headers={
        "Content-Type": "application/x-www-form-urlencoded", "Origin": "null"})
    assert opaque.status_code == 403
    same = closed.post("/dashboard/login", content=f"key={key}&next=/dashboard", headers={
        "Content-Type": "application/x-www-form-urlencoded", "Origin": "http://testserver"})
    assert same.status_code == 303


def test_logout_deletes_the_cookie(closed: TestClient) -> None:
    _, key = _key(closed, "read")
    _login(closed, key)
    answer = closed.post("/dashboard/logout")
    assert answer.status_code == 303 and f'{COOKIE}=""' in answer.headers["set-cookie"]
    assert closed.get("/dashboard").status_code == 303
