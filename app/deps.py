"""FastAPI dependencies: ``RuntimeDep``, ``SessionDep`` and the API key scopes
(``IngestScope``, ``ReadScope`` for ``dependencies=[...]``; ``AdminDep`` as a parameter)."""

from __future__ import annotations

import hmac
from collections.abc import Iterator
from typing import Annotated, Any, NoReturn

from fastapi import Depends, FastAPI, Request, Security
from fastapi.concurrency import run_in_threadpool
from fastapi.security import APIKeyHeader
from sqlalchemy.orm import Session

from app.errors import AdminDisabled, Forbidden, Unauthorized
from app.runtime import Runtime
from app.schemas.keys import Scope
from app.services import keys as key_service
from app.services.keys import ANONYMOUS, BOOTSTRAP_ADMIN, Principal
from app.settings import Settings


async def get_runtime(request: Request) -> Runtime:
    """The application's :class:`~app.runtime.Runtime` (async: no thread-pool hop)."""
    runtime: Runtime = request.app.state.runtime
    return runtime


RuntimeDep = Annotated[Runtime, Depends(get_runtime)]


def get_session(rt: RuntimeDep) -> Iterator[Session]:
    """A database session closed after the request."""
    with rt.sessions() as session:
        yield session


SessionDep = Annotated[Session, Depends(get_session)]

#: The ``X-API-Key`` security scheme (the Authorize button of /docs).
api_key_header = APIKeyHeader(
    name="X-API-Key",
    scheme_name="ApiKey",
    auto_error=False,
    description="A client key created by POST /admin/keys, or ADMIN_API_KEY (every "
    "scope). Scopes: ingest, read, admin (admin implies both). With REQUIRE_API_KEYS false "
    "(the default) ingest and read routes are open and admin routes need an admin key.",
)


def _bootstrap_secret(rt: Runtime) -> bytes | None:
    configured = rt.settings.admin_api_key
    return configured.get_secret_value().encode("utf-8") if configured is not None else None


def _lookup(rt: Runtime, key: str) -> Principal | None:
    with rt.sessions() as session:
        return key_service.lookup(session, key)


def _any_live_admin(rt: Runtime) -> bool:
    with rt.sessions() as session:
        return key_service.any_live_admin(session)


class ScopeGuard:
    """Dependency admitting a request whose ``X-API-Key`` grants ``scope``.

    A given key is always checked: unknown or revoked is 401, one without the scope 403.
    Without a key, ``ingest`` and ``read`` routes are open unless ``REQUIRE_API_KEYS``;
    ``admin`` routes answer 401, or 503 while no admin credential exists at all (neither
    ``ADMIN_API_KEY`` nor an unrevoked stored admin key).
    """

    def __init__(self, scope: Scope) -> None:
        self.scope = scope

    async def __call__(
        self, rt: RuntimeDep, key: Annotated[str | None, Security(api_key_header)]
    ) -> Principal:
        principal = await self._identify(rt, key)
        if principal is None:
            await self._refuse(rt)
        elif self.scope not in principal.scopes:
            if principal is not ANONYMOUS:
                raise Forbidden(f"X-API-Key {principal.name!r} lacks the {self.scope!r} scope")
            if self.scope == "admin" or rt.settings.require_api_keys:
                await self._refuse(rt)
        return principal

    @staticmethod
    async def _identify(rt: Runtime, key: str | None) -> Principal | None:
        """ANONYMOUS without a key, None for an unknown key (looked up off the event loop)."""
        if not key:
            return ANONYMOUS
        secret = _bootstrap_secret(rt)
        if secret is not None and hmac.compare_digest(
            key.encode("utf-8", "surrogateescape"), secret
        ):
            return BOOTSTRAP_ADMIN
        stored = await run_in_threadpool(_lookup, rt, key)
        if stored is not None and stored.revoked:
            raise Unauthorized("X-API-Key revoked")
        return stored

    async def _refuse(self, rt: Runtime) -> NoReturn:
        """401, or 503 on an admin route while no admin credential exists at all."""
        if self.scope == "admin" and _bootstrap_secret(rt) is None:
            if not await run_in_threadpool(_any_live_admin, rt):
                raise AdminDisabled("admin disabled: no ADMIN_API_KEY configured")
        raise Unauthorized("missing or wrong X-API-Key")


def require_scope(scope: Scope) -> Any:
    """``Security`` dependency on ``scope``; OpenAPI lists ``{"ApiKey": [scope]}``."""
    return Security(ScopeGuard(scope), scopes=[scope])


def document_open_access(app: FastAPI, settings: Settings) -> None:
    """In open mode (``REQUIRE_API_KEYS`` false) list an empty requirement beside the key on
    every ``ingest`` and ``read`` operation of the OpenAPI document: the key is optional there."""
    if settings.require_api_keys:
        return
    build = app.openapi

    def openapi() -> dict[str, Any]:
        spec = build()
        for item in spec.get("paths", {}).values():
            for operation in item.values():
                security = operation.get("security") if isinstance(operation, dict) else None
                if security and {} not in security and all(
                    "admin" not in scopes for requirement in security
                    for scopes in requirement.values()
                ):
                    security.append({})
        return spec

    app.openapi = openapi  # type: ignore[method-assign]


#: Route dependencies, e.g. ``@router.get(..., dependencies=[ReadScope])``.
IngestScope = require_scope("ingest")
ReadScope = require_scope("read")
AdminScope = require_scope("admin")
#: Admin parameter: ``_: AdminDep``; the value is the :class:`Principal`.
AdminDep = Annotated[Principal, AdminScope]
