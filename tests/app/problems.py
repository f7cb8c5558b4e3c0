"""Reading error answers in tests: every one is an RFC 9457 problem document."""

from __future__ import annotations

from typing import Any


def error_of(resp: Any) -> tuple[str, str]:
    """``(error, detail)`` of a problem answer, after checking its media type and status."""
    assert resp.headers["content-type"] == "application/problem+json", resp.text
    body = resp.json()
    assert body["status"] == resp.status_code, body
    return body["error"], body["detail"]
