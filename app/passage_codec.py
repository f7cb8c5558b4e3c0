"""Stored form of an acknowledged passage answer, and its exact inverse.

A passage answer (``PassageOut`` as JSON, about 3.6 KB) is stored as

- **typed columns** (``app.orm.passages_table``): ids, times, verdict, governing criterion,
  inputs, and per output the expected and characteristic value, utilisation and measured
  value - what listings, summaries and archives query;
- a **context** (``passage_contexts``) shared by the passages of one model and limit set:
  model id, input names, and per response its name, unit, skill, surrogate error, limit and
  the limit's basis; addressed by the hash of its content, so equal contexts are one row;
- a packed **detail**: the remaining numbers as float64 (spreads, intervals, expected
  utilisations, residuals, z) and the verdict's reason, warnings and anomalies as
  zlib-compressed JSON.

:func:`decode` rebuilds the answer with the same keys, in the same order, with the same
floats, so its JSON is byte-identical to what was acknowledged; :func:`encode` checks that
before anything is stored.
"""

from __future__ import annotations

import functools
import hashlib
import json
import struct
import zlib
from collections.abc import Mapping
from datetime import datetime
from typing import Any

import orjson
from pydantic import TypeAdapter

from app.orm import KNOWN_FEATURE_COLUMNS, RESPONSE_COLUMN_KINDS, response_column
from app.schemas.common import StoredDatetime
from app.vocab import OUTPUT_NAMES

#: First byte of a ``detail``; a new layout gets a new number and this module keeps reading
#: the old ones. Version 0 holds the whole answer verbatim (zlib-compressed JSON): answers
#: stored before this layout that it cannot represent exactly (migration 0007).
DETAIL_VERSION = 1
VERBATIM_VERSION = 0
#: Per response, the float64 numbers of a ``detail`` (version 1); NaN stands for null.
DETAIL_FLOATS = ("std", "interval_low", "interval_high", "scatter_cov", "expected_utilisation",
                 "residual", "z")
#: Preset zlib dictionary of the text part (version 1): phrases of verdict reasons and
#: warnings. Never edit it; a new dictionary needs a new DETAIL_VERSION.
_ZDICT_V1 = (
    b'["max_midspan_displacement_m: max_deck_acceleration_m_s2: max_wheel_unloading_rate: '
    b"max_derailment_coefficient: max_carbody_vertical_acceleration_m_s2: "
    b"max_carbody_lateral_acceleration_m_s2: characteristic value  m/s^2 is  of the limit  "
    b"(< 0.8) (>= 0.8) (>= 1) outside the model's validated domain speed_kmh "
    b'carbody_mass_kg elastic_modulus_pa damping_ratio",[],[]]'
)
_TIME = TypeAdapter(StoredDatetime)
#: Per output, its value, characteristic, utilisation and measured column names.
_COLUMNS = {o: tuple(response_column(o, k) for k in RESPONSE_COLUMN_KINDS) for o in OUTPUT_NAMES}


class CodecError(RuntimeError):
    """An answer this layout cannot store exactly (a programming error, never user input)."""


def _canonical(value: Any) -> bytes:
    return json.dumps(value, sort_keys=True, separators=(",", ":"), ensure_ascii=False,
                      allow_nan=False).encode()


def answer_json(value: Any) -> bytes:
    """The JSON the service answers with (starlette's JSONResponse encoding)."""
    return json.dumps(value, ensure_ascii=False, allow_nan=False, indent=None,
                      separators=(",", ":")).encode()


def page_json(value: Any) -> bytes:
    """JSON of a page of many answers (listings), by orjson: some 25 times faster than the
    stdlib on these float-heavy pages. The same keys, order and float values as
    :func:`answer_json`, though a number's text may differ (``1e-05`` is ``0.00001``); the
    acknowledged bytes are those of :func:`answer_json` (replays, GET by id, batches)."""
    return orjson.dumps(value)


def criterion_code(name: str | None) -> int | None:
    """Stored code of a governing criterion: its position in ``app.vocab.OUTPUT_NAMES``
    (which only ever grows at the end)."""
    return None if name is None else OUTPUT_NAMES.index(name)


def criterion_name(code: int | None) -> str | None:
    """Inverse of :func:`criterion_code`."""
    return None if code is None else OUTPUT_NAMES[code]


def context_of(answer: Mapping[str, Any]) -> dict[str, Any]:
    """The shared part of ``answer`` (see the module docstring)."""
    return {
        "characteristic_quantile": answer["characteristic_quantile"],
        "model_id": answer["model_id"],
        "inputs": list(answer["inputs"]),
        "responses": [{k: r[k] for k in _SHARED} for r in answer["responses"]],
    }


def context_id(body: Mapping[str, Any]) -> int:
    """Content address of a context: the first 8 bytes of its canonical JSON's sha256, as a
    signed 64-bit integer."""
    return int.from_bytes(hashlib.sha256(_canonical(body)).digest()[:8], "big", signed=True)


def _pack_floats(values: list[float | None], same: list[bool]) -> bytes:
    """Null mask, then a mask of the values equal to their response's characteristic value
    (the 95 % bound usually is), then the other values as little-endian float64."""
    rest = [v for v, s in zip(values, same, strict=True) if v is not None and not s]
    return (_mask([v is None for v in values]) + _mask(same)
            + struct.pack(f"<{len(rest)}d", *rest))


def _unpack_floats(data: bytes, n: int, characteristic: list[float]
                   ) -> tuple[list[float | None], int]:
    """Inverse of :func:`_pack_floats` from offset 1; returns the values and the end offset."""
    width = (n + 7) // 8
    null = int.from_bytes(data[1:1 + width], "little")
    same = int.from_bytes(data[1 + width:1 + 2 * width], "little")
    k = n - (null | same).bit_count()
    start = 1 + 2 * width
    source = (*struct.unpack_from(f"<{k}d", data, start), *characteristic, None)
    return [source[i] for i in _float_sources(n, null, same)], start + 8 * k


@functools.lru_cache(maxsize=4096)
def _float_sources(n: int, null: int, same: int) -> tuple[int, ...]:
    """Where each of the ``n`` values of a packed detail comes from, as indices into (the
    stored floats, the responses' characteristic values, None): masks repeat from passage
    to passage, so each pair is worked out once."""
    k = n - (null | same).bit_count()
    per = len(DETAIL_FLOATS)
    stored = iter(range(k))
    return tuple(k + n // per if null >> i & 1 else k + i // per if same >> i & 1
                 else next(stored) for i in range(n))


def _mask(bits: list[bool]) -> bytes:
    return sum(1 << i for i, b in enumerate(bits) if b).to_bytes((len(bits) + 7) // 8, "little")


def _identical(a: float | None, b: float | None) -> bool:
    """Same float64 bits (so 0.0 and -0.0 differ)."""
    return a is not None and b is not None and struct.pack("<d", a) == struct.pack("<d", b)


def _compress(text: bytes) -> bytes:
    co = zlib.compressobj(9, zdict=_ZDICT_V1)
    return co.compress(text) + co.flush()


def _decompress(data: bytes) -> bytes:
    do = zlib.decompressobj(zdict=_ZDICT_V1)
    return do.decompress(data) + do.flush()


def encode(answer: Mapping[str, Any], passed_at: datetime, created_at: datetime,
           request_sha256: str | None) -> tuple[dict[str, Any], int, dict[str, Any]]:
    """Split an answer into its passage row, context id and context body.

    ``passed_at`` and ``created_at`` are the answer's times as datetimes; ``request_sha256``
    the hex digest of the request (None without a ``client_passage_id``).

    Raises
    ------
    CodecError
        :func:`decode` would not give back ``answer`` byte for byte.
    """
    cid, body = _context(answer)
    responses = answer["responses"]
    row = _typed_columns(answer, passed_at, created_at, request_sha256, cid)
    floats: list[float | None] = []
    same: list[bool] = []
    for r in responses:
        low, high = r["interval_90"]
        floats += [r["std"], low, high, r["scatter_cov"], r["expected_utilisation"],
                   r["residual"], r["z"]]
        same += [False, False, _identical(high, r["characteristic_value"])] + [False] * 4
    text = _canonical([answer["verdict_reason"], answer["warnings"], answer["anomalies"]])
    row["detail"] = bytes([DETAIL_VERSION]) + _pack_floats(floats, same) + _compress(text)
    if not _same(decode(row, body), answer):
        raise CodecError(f"passage {answer['id']}: the stored form would change the answer")
    return row, cid, body


_SHARED = ("name", "unit", "skill", "surrogate_log_std", "limit", "limit_basis")
_known: dict[tuple[Any, ...], tuple[int, dict[str, Any]]] = {}


def _context(answer: Mapping[str, Any]) -> tuple[int, dict[str, Any]]:
    """Id and body of the answer's context (memoised: hashing JSON per passage is slow)."""
    key = (answer["characteristic_quantile"], answer["model_id"], tuple(answer["inputs"]),
           *(tuple(r[k] for k in _SHARED) for r in answer["responses"]))
    found = _known.get(key)
    if found is None:
        body = context_of(answer)
        found = _known[key] = (context_id(body), body)
    return found


def _same(a: Mapping[str, Any], b: Mapping[str, Any]) -> bool:
    """Equal with the keys in the same order: the JSON texts are identical (floats come back
    as the same float64, so == is exact here; cheaper than encoding both)."""
    def keys(x: Mapping[str, Any]) -> list[list[str]]:
        return [list(x), list(x["inputs"]), *(list(r) for r in x["responses"])]

    return a == b and keys(a) == keys(b)


def _typed_columns(answer: Mapping[str, Any], passed_at: datetime, created_at: datetime,
                   request_sha256: str | None, cid: int) -> dict[str, Any]:
    """The typed columns of a passage row from what the answer has (every output's columns,
    null where it has no such response)."""
    responses = {r.get("name"): r for r in answer.get("responses", [])}
    row: dict[str, Any] = {
        "id": answer["id"],
        "bridge_id": answer["bridge_id"],
        "passed_at": passed_at,
        "created_at": created_at,
        "verdict": answer["verdict"],
        "governing_criterion": criterion_code(answer.get("governing_criterion")),
        "max_utilisation": answer.get("max_utilisation"),
        "in_domain": bool(answer.get("in_domain", True)),
        "monitored": bool(answer.get("monitored", False)),
        "model_version": str(answer.get("model_version", "")),
        "client_passage_id": answer.get("client_passage_id"),
        "request_sha256": bytes.fromhex(request_sha256) if request_sha256 else None,
        "context_id": cid,
        **{name: answer.get("inputs", {}).get(name) for name in KNOWN_FEATURE_COLUMNS},
    }
    for output, (value, characteristic, utilisation, measured) in _COLUMNS.items():
        r = responses.get(output, {})
        row[value], row[characteristic] = r.get("value"), r.get("characteristic_value")
        row[utilisation], row[measured] = r.get("utilisation"), r.get("measured")
    return row


def encode_verbatim(answer: Mapping[str, Any], passed_at: datetime, created_at: datetime,
                    request_sha256: str | None) -> tuple[dict[str, Any], int, dict[str, Any]]:
    """Like :func:`encode` for an answer of an older layout: the typed columns hold what the
    answer has, the detail the whole answer verbatim."""
    body: dict[str, Any] = {"verbatim": True}
    cid = context_id(body)
    row = _typed_columns(answer, passed_at, created_at, request_sha256, cid)
    row["detail"] = bytes([VERBATIM_VERSION]) + zlib.compress(answer_json(answer), 9)
    return row, cid, body


def decode(row: Mapping[str, Any], body: Mapping[str, Any]) -> dict[str, Any]:
    """The answer of a stored passage ``row`` (a mapping of its columns) with its context
    ``body``, key for key and float for float as acknowledged.

    Raises
    ------
    CodecError
        The detail has a layout version this code does not know.
    """
    detail: bytes = row["detail"]
    if detail[0] == VERBATIM_VERSION:
        answer: dict[str, Any] = json.loads(zlib.decompress(detail[1:]))
        return answer
    if detail[0] != DETAIL_VERSION:
        raise CodecError(f"passage {row['id']}: unknown detail layout {detail[0]}")
    shapes = body["responses"]
    n = len(shapes) * len(DETAIL_FLOATS)
    columns = [_COLUMNS[s["name"]] for s in shapes]
    floats, end = _unpack_floats(detail, n, [row[c[1]] for c in columns])
    reason, warnings, anomalies = json.loads(_decompress(detail[end:]).decode())
    responses = []
    for i, (shape, (value, characteristic, utilisation, measured)) in enumerate(
            zip(shapes, columns, strict=True)):
        std, low, high, scatter, expected_u, residual, z = floats[7 * i:7 * i + 7]
        responses.append({
            "name": shape["name"],
            "unit": shape["unit"],
            "value": row[value],
            "std": std,
            "interval_90": [low, high],
            "characteristic_value": row[characteristic],
            "skill": shape["skill"],
            "scatter_cov": scatter,
            "surrogate_log_std": shape["surrogate_log_std"],
            "limit": shape["limit"],
            "limit_basis": shape["limit_basis"],
            "utilisation": row[utilisation],
            "expected_utilisation": expected_u,
            "measured": row[measured],
            "residual": residual,
            "z": z,
        })
    return {
        "id": row["id"],
        "bridge_id": row["bridge_id"],
        "passed_at": _TIME.dump_python(row["passed_at"], mode="json"),
        "created_at": _TIME.dump_python(row["created_at"], mode="json"),
        "client_passage_id": row["client_passage_id"],
        "inputs": {name: row[name] for name in body["inputs"]},
        "responses": responses,
        "characteristic_quantile": body["characteristic_quantile"],
        "governing_criterion": criterion_name(row["governing_criterion"]),
        "max_utilisation": row["max_utilisation"],
        "verdict": row["verdict"],
        "verdict_reason": reason,
        "in_domain": row["in_domain"],
        "warnings": warnings,
        "anomalies": anomalies,
        "monitored": row["monitored"],
        "model_id": body["model_id"],
        "model_version": row["model_version"],
    }
