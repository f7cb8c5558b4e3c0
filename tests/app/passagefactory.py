"""Synthetic passage answers in the served layout, and their stored rows (app.passage_codec)."""

from __future__ import annotations

from datetime import datetime
from typing import Any

from app.orm import utcnow
from app.passage_codec import encode
from app.schemas.passages import PassageOut, ResponseValue


def answer(i: int, key: str | None = None, passed_at: datetime | None = None,
           utilisation: float = 0.5, verdict: str = "pass"
           ) -> tuple[dict[str, Any], datetime, datetime]:
    """A served answer (JSON) of passage number ``i`` with one response, its passage and
    creation times."""
    now = utcnow()
    when = passed_at or now
    limit = 0.6
    out = PassageOut(
        id=f"{i:032x}", bridge_id="b", passed_at=when, created_at=now, client_passage_id=key,
        inputs={"speed_kmh": 250.0 + i % 100, "carbody_mass_kg": 44000.0},
        responses=[ResponseValue(
            name="max_wheel_unloading_rate", unit="1", value=utilisation * limit * 0.8,
            std=0.01, interval_90=(0.1, utilisation * limit), characteristic_value=utilisation
            * limit, skill=0.5, scatter_cov=0.2, surrogate_log_std=0.05, limit=limit,
            limit_basis="dP/P <= 0.6 (TB 10621)", utilisation=utilisation,
            expected_utilisation=utilisation * 0.8)],
        characteristic_quantile=0.95, governing_criterion="max_wheel_unloading_rate",
        max_utilisation=utilisation, verdict=verdict, verdict_reason="synthetic", in_domain=True,
        warnings=[], model_id="b/1", model_version="1")
    return out.model_dump(mode="json"), when, now


def stored(i: int, key: str | None = None, **kwargs: Any
           ) -> tuple[dict[str, Any], dict[int, dict[str, Any]]]:
    """The passage row of :func:`answer` and its context ``{id: body}``, for the writer."""
    served, when, now = answer(i, key, **kwargs)
    row, cid, body = encode(served, when, now, "0" * 64 if key else None)
    return row, {cid: body}
