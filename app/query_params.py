"""Unknown query parameters are refused (422), for every route, from its declared ones.

:func:`refuse_unknown_query_parameters` is an app-level dependency: it reads the matched
route's dependency tree (its own parameters and those of every sub-dependency, router- and
app-level ones included), so a typo such as ``?bridge=x`` for ``?bridge_id=x`` is an error
naming the parameter and the accepted ones instead of being silently ignored.
"""

from __future__ import annotations

from typing import Any

from fastapi import Request
from fastapi.dependencies.models import Dependant
from pydantic import BaseModel

from app.errors import InvalidInput


def _names(field: Any) -> list[str]:
    """The query names of one declared parameter (a pydantic model of parameters: its
    fields)."""
    annotation = getattr(field.field_info, "annotation", None)
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [info.validation_alias if isinstance(info.validation_alias, str)
                else info.alias or name for name, info in annotation.model_fields.items()]
    return [field.validation_alias or field.alias]


def declared_query_parameters(dependant: Dependant) -> set[str]:
    """Every query parameter name of ``dependant`` and its sub-dependencies."""
    names: set[str] = set()
    pending = [dependant]
    while pending:
        current = pending.pop()
        for field in current.query_params:
            names.update(_names(field))
        pending.extend(current.dependencies)
    return names


def _route_dependant(request: Request) -> Dependant | None:
    # FastAPI keeps the route as included (with the dependencies of every level) in its own
    # scope entry; scope["route"] is the route as declared (its router's dependencies only).
    included = request.scope.get("fastapi", {}).get("effective_route_context")
    dependant = getattr(included, "dependant", None)
    if dependant is None:
        dependant = getattr(request.scope.get("route"), "dependant", None)
    return dependant if isinstance(dependant, Dependant) else None


async def refuse_unknown_query_parameters(request: Request) -> None:
    """Raise :class:`InvalidInput` (422) naming each query parameter the route does not take
    (async: it only reads the request, so it runs on the event loop without a thread hop).

    Raises
    ------
    InvalidInput
        With ``fields`` naming each unknown parameter and listing the accepted ones.
    """
    if not request.query_params:
        return  # most requests: nothing to walk the dependency tree for
    dependant = _route_dependant(request)
    if dependant is None:
        return
    given = list(dict.fromkeys(request.query_params.keys()))
    accepted = declared_query_parameters(dependant)
    unknown = [name for name in given if name not in accepted]
    if not unknown:
        return
    allowed = ", ".join(sorted(accepted)) if accepted else "none"
    message = f"unknown query parameter; accepted: {allowed}"
    fields = {f"query.{name}": f"query.{name}: {message}" for name in unknown}  # as FastAPI's
    raise InvalidInput("; ".join(fields.values()), fields)
