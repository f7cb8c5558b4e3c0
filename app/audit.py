"""Audit trail: one log line per admin action (bridge changes, activations, keys, jobs)."""

from __future__ import annotations

import logging

log = logging.getLogger("bridgesafe.audit")


def audit(event: str, **fields: object) -> None:
    """Log the admin action ``event`` (dotted name, e.g. ``model.activated``) with its fields.

    The JSON log formatter (app.observability) writes ``fields`` as the line's ``audit``
    member, beside the request id of the request that made the change.
    """
    log.info(event, extra={"audit": {"event": event, **fields}})
