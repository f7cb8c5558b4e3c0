"""Passage service: evaluate, store durably (group commit), replay, list and export."""

from __future__ import annotations

import hashlib
import json
import uuid
from collections.abc import Iterator, Sequence
from datetime import MAXYEAR, UTC, datetime, timedelta
from typing import Any

import anyio.to_thread
from sqlalchemy import Select
from sqlalchemy.orm import Session

from app import passage_store as store
from app.errors import Conflict, InvalidInput, NotFound
from app.evaluation import Evaluation, PassageInputs, evaluate
from app.monitoring.monitor import Batch, MonitoredPassage, Residuals
from app.monitoring.residuals import SensorNoise
from app.orm import response_column, utcnow
from app.passage_codec import encode
from app.runtime import Runtime
from app.schemas.bridges import BridgeOut
from app.schemas.passages import (
    CursorPosition,
    ListOrder,
    PassageIn,
    PassageOut,
    ResponseValue,
    decode_cursor,
    encode_cursor,
)
from app.schemas.summary import P95_METHOD, Bucket
from app.services.bridges import criteria_of, noise_of
from app.surrogate import Surrogate
from app.vocab import FEATURE_NAMES, KNOWN_OUTPUTS, OUTPUT_NAMES, OutputName, Verdict
from app.writer import DuplicatePassage

#: Attempts when a concurrent request stores the same idempotency key first.
_MAX_ATTEMPTS = 3


def request_hash(req: PassageIn) -> str:
    """sha256 of the canonical JSON of a request, to recognise an identical retry."""
    body = json.dumps(req.model_dump(mode="json"), sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(body.encode()).hexdigest()


def _inputs(req: PassageIn) -> PassageInputs:
    """What the evaluation reads of a request."""
    return PassageInputs(given={name: getattr(req, name) for name in FEATURE_NAMES},
                         measured=req.measured.given() if req.measured else {},
                         strict=req.strict)


def _stored(rt: Runtime, keys: list[tuple[str, str]]) -> dict[tuple[str, str], Any]:
    if not keys:
        return {}
    with rt.sessions() as session:
        return store.by_client_ids(session, keys)


async def record(rt: Runtime, reqs: Sequence[PassageIn]) -> tuple[list[dict[str, Any]], int]:
    """Evaluate and store passages atomically; returns (answers, number replayed).

    An item whose ``client_passage_id`` is already stored with the same body gets
    the stored answer; with a different body the whole call fails. The evaluation runs in
    the thread pool (a 1000-passage batch takes some 100 ms of CPU), never on the event loop.

    A single passage is stored optimistically: its key is looked up only once the insert
    collides (a retry is rare and costs one evaluation more; the lookup would cost every
    other request a query). A batch looks its keys up first, in one query.

    Raises
    ------
    Conflict
        An idempotency key is stored with a different body.
    InvalidInput
        Batch too large or a key repeated inside the batch.
    """
    if len(reqs) > rt.settings.max_batch_size:
        raise InvalidInput(
            f"passages: {len(reqs)} items, allowed at most {rt.settings.max_batch_size}"
        )
    keys = [(r.bridge_id, r.client_passage_id) for r in reqs if r.client_passage_id]
    if len(set(keys)) != len(keys):
        raise InvalidInput("passages: client_passage_id repeated inside the batch")
    bridges = [rt.bridge(r.bridge_id) for r in reqs]
    models = [rt.models.get(r.bridge_id) for r in reqs]
    hashes: list[str] | None = None
    for attempt in range(_MAX_ATTEMPTS):
        hashes, answers, rows, contexts, batch = await anyio.to_thread.run_sync(
            _prepare, rt, reqs, bridges, models, keys if attempt or len(reqs) > 1 else [],
            hashes,
        )
        if not rows:
            return answers, len(reqs)
        try:
            await rt.writer.write(rows, batch, contexts)
        except DuplicatePassage:
            continue
        return answers, len(reqs) - len(rows)
    raise Conflict("client_passage_id stored concurrently by another request; retry")


def _prepare(
    rt: Runtime,
    reqs: Sequence[PassageIn],
    bridges: list[BridgeOut],
    models: list[Surrogate],
    keys: list[tuple[str, str]],
    hashes: list[str] | None,
) -> tuple[list[str], list[dict[str, Any]], list[dict[str, Any]], dict[int, dict[str, Any]],
           Batch | None]:
    """Blocking part of :func:`record`: request hashes (computed once), stored replays,
    evaluation of the new passages, their rows, contexts and monitoring batch.

    Returns (hashes, answers in request order, rows to write, their contexts by id,
    monitoring batch or None).
    """
    if hashes is None:
        hashes = [request_hash(r) if r.client_passage_id else "" for r in reqs]
    stored = _stored(rt, keys)
    answers: list[dict[str, Any] | None] = [None] * len(reqs)
    replays: dict[int, Any] = {}
    for i, req in enumerate(reqs):
        row = stored.get((req.bridge_id, req.client_passage_id or ""))
        if row is None:
            continue
        if row.request_sha256 != bytes.fromhex(hashes[i]):
            raise Conflict(
                f"client_passage_id {req.client_passage_id!r} was stored with a different body"
            )
        replays[i] = row
    if replays:
        with rt.sessions() as session:
            for i, answer in zip(replays, store.answers(session, list(replays.values())),
                                 strict=True):
                answers[i] = answer
    new = [i for i, a in enumerate(answers) if a is None]
    criteria = {b.id: criteria_of(b) for b in {id(b): b for b in bridges}.values()}
    evals = evaluate(
        [_inputs(reqs[i]) for i in new],
        [criteria[bridges[i].id] for i in new],
        [models[i] for i in new],
        rt.settings.warning_utilisation,
        rt.settings.characteristic_quantile,
        rt.settings.anomaly_z,
    )
    now = utcnow()
    rows = []
    contexts: dict[int, dict[str, Any]] = {}
    monitored: list[tuple[PassageOut, Evaluation, Surrogate]] = []
    for i, ev in zip(new, evals, strict=True):
        req, model = reqs[i], models[i]
        out = PassageOut(
            id=uuid.uuid4().hex,
            bridge_id=req.bridge_id,
            passed_at=(req.passed_at or now).astimezone(UTC),
            created_at=now,
            client_passage_id=req.client_passage_id,
            inputs=ev.inputs,
            responses=[ResponseValue(**r._asdict()) for r in ev.responses],
            characteristic_quantile=ev.characteristic_quantile,
            governing_criterion=ev.governing_criterion,
            max_utilisation=ev.max_utilisation,
            verdict=ev.verdict,
            verdict_reason=ev.verdict_reason,
            in_domain=ev.in_domain,
            warnings=ev.warnings,
            anomalies=ev.anomalies,
            monitored=ev.monitored,
            model_id=model.model_id,
            model_version=model.version,
        )
        answer = out.model_dump(mode="json")
        answers[i] = answer
        if ev.monitored:
            monitored.append((out, ev, model))
        row, cid, body = encode(answer, out.passed_at, now, hashes[i] or None)
        rows.append(row)
        contexts[cid] = body
    batch = _monitoring(rt, monitored) if monitored else None
    return hashes, [a for a in answers if a is not None], rows, contexts, batch


def _monitoring(rt: Runtime, passages: list[tuple[PassageOut, Evaluation, Surrogate]]) -> Batch:
    """Residuals (passage order) and summed likelihood per bridge of monitored passages,
    each under the model that evaluated it."""
    batch = Batch()
    by_bridge: dict[str, list[MonitoredPassage]] = {}
    models: dict[str, Surrogate] = {}
    noise: dict[str, dict[str, SensorNoise]] = {}
    for out, ev, model in passages:
        measured = {r.name: r.measured for r in ev.responses if r.measured is not None}
        batch.residuals.append(Residuals(out.bridge_id, out.id, out.passed_at,
                                         {r.name: r.z for r in ev.responses if r.z is not None}))
        if out.bridge_id not in noise:
            noise[out.bridge_id] = noise_of(rt.bridge(out.bridge_id))
        by_bridge.setdefault(out.bridge_id, []).append(
            MonitoredPassage(ev.inputs, measured, noise[out.bridge_id]))
        models[out.bridge_id] = model
    for bridge_id, items in by_bridge.items():
        if rt.monitor.grid(models[bridge_id]) is not None:
            batch.likelihoods[bridge_id] = rt.monitor.likelihood(models[bridge_id], items)
    return batch


def page(
    session: Session,
    bridge_id: str | None,
    since: datetime | None,
    until: datetime | None,
    verdict: Verdict | None,
    cursor: str | None,
    limit: int,
    order: ListOrder = "asc",
    governing_criterion: OutputName | None = None,
) -> tuple[list[dict[str, Any]], str | None]:
    """One page of stored answers in ``order`` (of storage), and the cursor of the next page.

    ``cursor`` must have passed :data:`app.schemas.passages.Cursor`.
    """
    time_order = store.time_ordered(since, until, verdict, governing_criterion)
    after = _position(cursor, time_order)
    stmt = store.listing(bridge_id, since, until, verdict, governing_criterion, order)
    rows = store.listed(session, stmt, order, after, limit + 1)
    more = len(rows) > limit
    rows = rows[:limit]
    next_cursor = None
    if more and rows:
        passed_us, seq = store.position_of(rows[-1], time_order)
        next_cursor = encode_cursor(seq, passed_us)
    return store.answers(session, rows), next_cursor


def _position(cursor: str | None, time_order: bool) -> CursorPosition | None:
    """The position of a cursor (already checked by app.schemas.passages.Cursor).

    Raises
    ------
    InvalidInput
        A cursor of a listing in the other order (storage / passage time).
    """
    if cursor is None:
        return None
    position = decode_cursor(cursor)
    if (position[0] is not None) != time_order:
        message = ("query.cursor: a cursor of a listing with other filters (pass the same "
                   "filters and order as for the page that gave it)")
        raise InvalidInput(message, {"query.cursor": message})
    return position


def get(session: Session, passage_id: str) -> dict[str, Any]:
    """The stored answer of one passage.

    Raises
    ------
    NotFound
        No passage has this id.
    """
    row = store.by_id(session, passage_id)
    if row is None:
        raise NotFound(f"passage {passage_id!r} not found (never stored, or archived)")
    return store.answers(session, [row])[0]


CSV_COLUMNS = (
    [
        "id",
        "bridge_id",
        "passed_at",
        "created_at",
        "client_passage_id",
        "elastic_modulus_pa",
        "damping_ratio",
        "carbody_mass_kg",
        "speed_kmh",
    ]
    + sorted(KNOWN_OUTPUTS)
    + [f"{name}_characteristic" for name in sorted(KNOWN_OUTPUTS)]
    + [f"{name}_measured" for name in sorted(KNOWN_OUTPUTS)]
    + [f"{name}_z" for name in sorted(KNOWN_OUTPUTS)]
    + ["characteristic_quantile", "governing_criterion", "max_utilisation", "verdict",
       "verdict_reason", "in_domain", "anomalies", "monitored", "model_id"]
)


def _csv_cell(value: Any) -> str:
    text = "" if value is None else str(value)
    if any(c in text for c in ',"\n\r') or text[:1] in ("=", "+", "-", "@"):
        if text[:1] in ("=", "+", "@") or (text[:1] == "-" and not _is_number(text)):
            text = "'" + text
        return '"' + text.replace('"', '""') + '"'
    return text


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def csv_lines(
    rt: Runtime, bridge_id: str | None, since: datetime | None, until: datetime | None,
    verdict: Verdict | None, cursor: str | None, order: ListOrder = "asc",
    governing_criterion: OutputName | None = None,
) -> Iterator[str]:
    """Every matching passage as CSV lines (header first) in ``order``, read in pages of 1000.

    Arguments are checked before the first line is produced (errors are 4xx, not a
    broken stream); ``cursor`` must have passed :data:`app.schemas.passages.Cursor`.
    """
    time_order = store.time_ordered(since, until, verdict, governing_criterion)
    after = _position(cursor, time_order)
    stmt = store.listing(bridge_id, since, until, verdict, governing_criterion, order)
    return _csv_rows(rt, stmt, order, after, time_order)


def _csv_rows(rt: Runtime, stmt: Select[Any], order: ListOrder, after: CursorPosition | None,
              time_order: bool) -> Iterator[str]:
    yield ",".join(CSV_COLUMNS) + "\r\n"
    while True:
        with rt.sessions() as session:
            rows = store.listed(session, stmt, order, after, 1000)
            page_answers = store.answers(session, rows)
        if not rows:
            return
        for a in page_answers:
            values = {**a, **a["inputs"], **{r["name"]: r["value"] for r in a["responses"]},
                      **{f"{r['name']}_{suffix}": r.get(key) for r in a["responses"]
                         for suffix, key in (("characteristic", "characteristic_value"),
                                             ("measured", "measured"), ("z", "z"))},
                      "anomalies": " ".join(a.get("anomalies", []))}
            yield ",".join(_csv_cell(values.get(c)) for c in CSV_COLUMNS) + "\r\n"
        after = store.position_of(rows[-1], time_order)


#: Default summary window per bucket width, and the most buckets one query may span.
SUMMARY_DEFAULT_WINDOW = {"hour": timedelta(days=7), "day": timedelta(days=365),
                          "month": timedelta(days=3653)}
MAX_SUMMARY_BUCKETS = 10_000
_BUCKET_WIDTH = {"hour": timedelta(hours=1), "day": timedelta(days=1),
                 "month": timedelta(days=28)}


def _bucket_end(start: datetime, bucket: Bucket) -> datetime:
    """End of the bucket starting at ``start``; December 9999 (its end, year 10000, is past
    what a datetime holds) ends at the largest datetime, 9999-12-31T23:59:59.999999Z."""
    if bucket != "month":
        return start + _BUCKET_WIDTH[bucket]
    if start.year == MAXYEAR and start.month == 12:
        return datetime.max.replace(tzinfo=UTC)
    year, month = divmod(start.month, 12)
    return start.replace(year=start.year + year, month=month + 1)


def summary(rt: Runtime, session: Session, bridge_id: str, since: datetime | None,
            until: datetime | None, bucket: Bucket = "day") -> dict[str, Any]:
    """Counts, verdicts, and maximum and 95th percentile of each criterion's utilisation
    and each measured response, per UTC bucket of a bridge's passages (whole days and hours
    from the rollups, archived passages included; partial hours from the stored passages):
    an app.schemas.summary.BridgeSummary as plain values, datetimes aware in UTC (built here, not
    validated: some 40 ms for a year by day).

    Default window: the last 7 days (hour), 365 days (day) or 3653 days (month) up to now.

    Raises
    ------
    NotFound
        Unknown bridge.
    InvalidInput
        ``since`` not before ``until``, or more than MAX_SUMMARY_BUCKETS buckets.
    """
    rt.bridge(bridge_id)
    until = (until or utcnow()).astimezone(UTC)
    since = (since or until - SUMMARY_DEFAULT_WINDOW[bucket]).astimezone(UTC)
    if since >= until:
        message = "query.since: must be earlier than until"
        raise InvalidInput(message, {"query.since": message})
    if (until - since) / _BUCKET_WIDTH[bucket] > MAX_SUMMARY_BUCKETS:
        message = (f"query.since: at most {MAX_SUMMARY_BUCKETS} {bucket} buckets per query; "
                   "narrow since/until or use a wider bucket")
        raise InvalidInput(message, {"query.since": message})
    buckets = []
    for b in store.summary_rows(session, bridge_id, since, until, bucket):
        stats: dict[str, dict[str, Any]] = {"utilisation": {}, "measured": {}}
        for output in OUTPUT_NAMES:
            for kind in stats:
                found = b.stats.get(response_column(output, kind))
                if found is not None:
                    n, top, p95 = found
                    stats[kind][output] = {"n": n, "max": top, "p95": p95}
        buckets.append({"start": b.start, "end": _bucket_end(b.start, bucket),
                        "passages": b.passages, "verdicts": b.verdicts, **stats})
    return {"bridge_id": bridge_id, "bucket": bucket, "since": since, "until": until,
            "p95_method": P95_METHOD, "buckets": buckets}
