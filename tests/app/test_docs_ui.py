"""/docs and /redoc work with no internet: every URL they load is served by the app."""

from __future__ import annotations

import re

import pytest
from fastapi.testclient import TestClient

from app.main import create_app

_URL = re.compile(r"""(?:href|src|spec-url)="([^"]+)"|url: '([^']+)'""")
_TYPES = {".js": "javascript", ".css": "text/css", ".png": "image/png", ".json": "json"}


@pytest.fixture(scope="module")
def http() -> TestClient:
    return TestClient(create_app())  # no lifespan needed: the pages touch no database


@pytest.mark.parametrize(("page", "needs"), [
    ("/docs", {"swagger-ui-bundle.js", "swagger-ui.css", "openapi.json"}),
    ("/redoc", {"redoc.standalone.js", "openapi.json"}),
])
def test_page_loads_only_local_assets(http: TestClient, page: str, needs: set[str]) -> None:
    resp = http.get(page)
    assert resp.status_code == 200 and resp.headers["content-type"].startswith("text/html")
    assert "http://" not in resp.text and "https://" not in resp.text, "no other host"
    urls = [a or b for a, b in _URL.findall(resp.text)]
    assert {u.rsplit("/", 1)[1] for u in urls} >= needs
    for url in urls:
        assert url.startswith("/") and not url.startswith("//"), url
        asset = http.get(url)
        assert asset.status_code == 200, url
        kind = _TYPES[url[url.rfind("."):]]
        assert kind in asset.headers["content-type"], (url, asset.headers["content-type"])
        assert len(asset.content) > 100


def test_swagger_ui_has_no_validator_badge(http: TestClient) -> None:
    assert '"validatorUrl": null' in http.get("/docs").text


def test_swagger_ui_oauth2_redirect_page(http: TestClient) -> None:
    resp = http.get("/docs/oauth2-redirect")
    assert resp.status_code == 200 and "https://" not in resp.text
