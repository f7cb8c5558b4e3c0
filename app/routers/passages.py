"""Passages: evaluate and log one or a batch; list, filter, paginate, export CSV."""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import APIRouter, Header, Path, Query
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import JSONResponse, Response, StreamingResponse

from app.deps import IngestScope, ReadScope, RuntimeDep
from app.passage_codec import answer_json, page_json
from app.runtime import Runtime
from app.schemas.common import UtcSafeDatetime, error_responses
from app.schemas.passages import (
    PASSAGE_ID_PATTERN,
    Cursor,
    ListFormat,
    ListOrder,
    PassageBatchIn,
    PassageBatchOut,
    PassageIn,
    PassageOut,
    PassagePage,
)
from app.services import passages as service
from app.vocab import OutputName, Verdict

router = APIRouter(prefix="/v1/passages", tags=["passages"],
                   responses=error_responses(401, 403))
_WINDOW = " (ISO 8601 with zone; 1970-01-01T00:00:00Z to 9999-12-30T23:59:59Z in UTC)"
_SINCE = "passed_at >= since" + _WINDOW
_UNTIL = "passed_at < until" + _WINDOW
_CURSOR = "next_cursor of the previous page (same filters and order)"
_ORDER = "asc: oldest first (default); desc: newest first"
_GOVERNING = "only passages whose governing criterion (largest utilisation) is this output"
#: Unknown bridge (404), idempotency conflict or no active model (409), body above the cap
#: (413), failed database write (503).
_INGEST_ERRORS = error_responses(404, 409, 413, 503)


@router.post(
    "",
    status_code=201,
    dependencies=[IngestScope],
    response_model=PassageOut,
    responses={
        **_INGEST_ERRORS,
        200: {"model": PassageOut, "description": "Idempotent replay: stored answer"},
        201: {"description": "Evaluated and durably stored", "headers": {"Location": {
            "description": "URL of the stored passage", "schema": {"type": "string"}}}},
    },
)
async def post_passage(data: PassageIn, rt: RuntimeDep) -> JSONResponse:
    """Evaluate one passage; answered 201 (``Location`` its URL) only after it is durably
    stored."""
    answers, replayed = await service.record(rt, [data])
    if replayed:
        return JSONResponse(answers[0], status_code=200)
    return JSONResponse(answers[0], status_code=201,
                        headers={"Location": f"{router.prefix}/{answers[0]['id']}"})


@router.post("/batch", status_code=201, response_model=PassageBatchOut,
             dependencies=[IngestScope], responses=_INGEST_ERRORS)
async def post_batch(data: PassageBatchIn, rt: RuntimeDep) -> JSONResponse:
    """Evaluate up to 1000 passages, stored in one transaction (all or none).

    No ``Location``: a batch creates many resources, each answer names its ``id``
    (``GET /v1/passages/{id}``). The answer is encoded in the thread pool too."""
    answers, replayed = await service.record(rt, data.passages)
    body = {"passages": answers, "created": len(answers) - replayed, "replayed": replayed}
    status = 201 if len(answers) > replayed else 200
    return await run_in_threadpool(JSONResponse, body, status_code=status)


@router.get(
    "",
    response_model=PassagePage,
    dependencies=[ReadScope],
    responses={200: {"content": {"text/csv": {}}, "description": "JSON page or CSV export"}},
)
async def list_passages(
    rt: RuntimeDep,
    bridge_id: Annotated[str | None, Query(max_length=64)] = None,
    since: Annotated[UtcSafeDatetime | None, Query(description=_SINCE)] = None,
    until: Annotated[UtcSafeDatetime | None, Query(description=_UNTIL)] = None,
    verdict: Verdict | None = None,
    governing_criterion: Annotated[OutputName | None, Query(description=_GOVERNING)] = None,
    cursor: Annotated[Cursor | None, Query(max_length=64, description=_CURSOR)] = None,
    limit: Annotated[int, Query(ge=1, le=1000)] = 100,
    order: Annotated[ListOrder, Query(description=_ORDER)] = "asc",
    format: ListFormat | None = None,
    accept: Annotated[str | None, Header(include_in_schema=False)] = None,
) -> Response:
    """Stored passages in storage order (``order``, oldest first by default); ``format=csv``
    (or Accept: text/csv) streams all matches from ``cursor`` on.

    Each item has the acknowledged answer's keys and values, float for float; the text of a
    number may differ (``1e-05`` is written ``0.00001``): GET /v1/passages/{id} gives the
    acknowledged bytes."""
    if format == "csv" or (format is None and accept is not None and "text/csv" in accept):
        lines = service.csv_lines(rt, bridge_id, since, until, verdict, cursor, order,
                                  governing_criterion)
        return StreamingResponse(
            lines,
            media_type="text/csv",
            headers={"Content-Disposition": 'attachment; filename="passages.csv"'},
        )
    body = await run_in_threadpool(_page, rt, bridge_id, since, until, verdict, cursor, limit,
                                   order, governing_criterion)
    return Response(body, media_type="application/json")


def _page(rt: Runtime, *query: Any) -> bytes:
    """The JSON of one page (:func:`app.services.passages.page` arguments after the session),
    read and encoded in one thread-pool call: each sync dependency would be another hop."""
    with rt.sessions() as session:
        items, next_cursor = service.page(session, *query)
    return page_json({"items": items, "next_cursor": next_cursor})


@router.get("/{passage_id}", response_model=PassageOut, dependencies=[ReadScope],
            responses=error_responses(404))
async def get_passage(
    passage_id: Annotated[str, Path(pattern=PASSAGE_ID_PATTERN)], rt: RuntimeDep
) -> Response:
    """The stored answer of one passage, exactly as acknowledged."""
    return Response(await run_in_threadpool(_one, rt, passage_id), media_type="application/json")


def _one(rt: Runtime, passage_id: str) -> bytes:
    with rt.sessions() as session:
        return answer_json(service.get(session, passage_id))
