"""Server-side behaviour of the pages that needs no browser: error pages, the reliability
query within the server's sample cap, the chart markup."""

from __future__ import annotations

import json
import re
from collections.abc import Callable

from fastapi.testclient import TestClient

from app.dashboard.svg import Bar, HLine, Series, bar_chart, line_chart, nice_ticks
from app.main import create_app
from app.settings import Settings


def test_unknown_bridge_passage_and_range_are_html_error_pages(client: TestClient) -> None:
    for path, status in (("/dashboard/bridges/nope", 404),
                         ("/dashboard/passages/" + "0" * 32, 404),
                         ("/dashboard/bridges/paper-23m?range=1y", 422),
                         ("/dashboard/bridges/paper-23m?rnage=24h", 422)):
        answer = client.get(path)
        assert answer.status_code == status, path
        assert answer.headers["content-type"].startswith("text/html")
        assert "default-src 'none'" in answer.headers["content-security-policy"]
    asset = client.get("/dashboard/static/dashboard.js")
    assert asset.headers["cache-control"] == "public, max-age=300"
    assert asset.headers["content-type"].startswith("text/javascript")
    assert client.get("/dashboard").headers["cache-control"] == "no-store"
    assert client.get("/dashboard/static/../main.py").status_code == 404
    assert client.get("/dashboard/static/secrets.txt").status_code == 404


def test_the_reliability_query_stays_within_the_sample_cap(
        make_settings: Callable[..., Settings]) -> None:
    with TestClient(create_app(make_settings(max_exceedance_samples=50_000,
                                             default_exceedance_samples=50_000))) as client:
        page = client.get("/dashboard/bridges/paper-23m")
    match = re.search(r"<code data-reliability-request>(.*?)</code>", page.text)
    assert match is not None
    request = json.loads(match[1].replace("&#34;", '"'))
    assert request["max_evaluations"] == 50_000
    assert request["passages_per_year"] == 36_500 and request["years"] == 1
    passages, whole = page.headers["server-timing"].split(", ")
    assert passages.startswith("passages;dur=") and whole.startswith("page;dur=")
    assert 0 <= float(passages.split("=")[1]) <= float(whole.split("=")[1])


def test_charts_carry_the_values_they_draw() -> None:
    svg = line_chart("c", "t", [Series("a", [0.0, 1.0, 2.0], [0.5, None, 0.25], "#000")],
                     "x", "y", hlines=[HLine(1.0, "limit")])
    assert 'data-values="[0.5, null, 0.25]"' in svg and 'data-y="1.0"' in svg
    path = re.search(r'<path d="([^"]*)"', svg)
    assert path is not None and path[1].count("M") == 2  # the missing value breaks the line
    bars = bar_chart("b", "t", [Bar("x<y", 0.1 + 0.2, "#000"), Bar("n", None, "#000")], "u")
    assert f'data-value="{0.1 + 0.2!r}"' in bars and 'data-value="null"' in bars
    assert "x&lt;y" in bars and "x<y" not in bars  # labels are escaped


def test_nice_ticks_are_round_and_cover_the_range() -> None:
    assert nice_ticks(0.0, 1.0) == [0.0, 0.2, 0.4, 0.6000000000000001, 0.8, 1.0]
    ticks = nice_ticks(0.00013, 0.00071)
    assert ticks[0] >= 0.00013 and ticks[-1] <= 0.00071 and 3 <= len(ticks) <= 7
