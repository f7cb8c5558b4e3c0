"""Who may read the dashboard: the ``read`` scope, as on the read API.

A browser cannot send ``X-API-Key`` when it follows a link, so the login form stores the key
in a cookie (:data:`COOKIE`: ``HttpOnly``, ``SameSite=Strict``, ``Path=/dashboard``, ``Secure``
over https) that only the /dashboard routes accept; the key is checked exactly like the header
(``app.deps.ScopeGuard``). With ``REQUIRE_API_KEYS`` false the pages are open like the read API.
No page shows a key.
"""

from __future__ import annotations

from typing import Annotated

from fastapi import Depends, Request

from app.deps import RuntimeDep, ScopeGuard
from app.services.keys import Principal

#: Name of the cookie holding the API key of a logged-in browser.
COOKIE = "bridgesafe_key"
#: Path the cookie is sent to.
COOKIE_PATH = "/dashboard"
_READ = ScopeGuard("read")


def sent_key(request: Request) -> str | None:
    """The key of the request: the dashboard cookie, else an ``X-API-Key`` header."""
    return request.cookies.get(COOKIE) or request.headers.get("X-API-Key") or None


async def check_key(rt: RuntimeDep, key: str | None) -> Principal:
    """The principal of ``key`` if it may read.

    Raises
    ------
    Unauthorized
        Unknown or revoked key, or none while keys are required.
    Forbidden
        A key without the ``read`` scope.
    """
    return await _READ(rt, key)


async def reader(request: Request, rt: RuntimeDep) -> Principal:
    """Dependency of every dashboard page: the reader (``read`` scope or open mode).

    Raises
    ------
    Unauthorized
        As :func:`check_key` (the pages answer it with the login form).
    Forbidden
        As :func:`check_key`.
    """
    return await check_key(rt, sent_key(request))


ReaderDep = Annotated[Principal, Depends(reader)]
