"""Model registry service: scan ``MODELS_DIR``, register, load and activate versions."""

from __future__ import annotations

import logging
import re
from pathlib import Path

from sqlalchemy.exc import SQLAlchemyError
from sqlalchemy.orm import Session

from app.audit import audit
from app.errors import Conflict, InvalidModel, NotFound
from app.orm import ModelRow, utcnow
from app.repositories import bridges as bridge_repo
from app.repositories import models as repo
from app.revision import bump
from app.runtime import Runtime
from app.schemas.models import ModelOut
from app.services.bridges import to_out
from app.surrogate import Card, Surrogate, file_sha256, parse_card, read_card

log = logging.getLogger(__name__)


def version_key(version: str) -> tuple[tuple[int, int | str], ...]:
    """Natural sort key: ``"2" < "10"``, numbers before words."""
    return tuple(
        (0, int(part)) if part.isdigit() else (1, part)
        for part in re.split(r"(\d+)", version)
        if part
    )


def register_dir(session: Session, model_dir: Path) -> ModelRow:
    """Register the model in ``model_dir`` after checking card and sha256; a version already
    registered with the same file is returned unchanged.

    A registered version is immutable: a changed file (even with the card's sha256 updated to
    match) is refused for good, at every start-up, until it gets a new version.

    Raises
    ------
    InvalidModel
        Bad card, sha256 mismatch, a bridge id the database does not know, or a registered
        version whose file changed (messages name the model, not the server's path).
    """
    where = _relative(model_dir)
    try:
        card = read_card(model_dir)
    except InvalidModel as exc:
        raise InvalidModel(exc.detail.replace(str(model_dir), where)) from None
    onnx_path = model_dir / card.onnx.file
    bridge_id, version = card.bridge_id, card.version
    if not onnx_path.is_file():
        raise InvalidModel(f"{where}: ONNX file {card.onnx.file} missing")
    sha = file_sha256(onnx_path)
    if sha != card.onnx.sha256.lower():
        raise InvalidModel(f"{where}: sha256 {sha} of {card.onnx.file} differs from the card's")
    if bridge_repo.get(session, bridge_id) is None:
        raise InvalidModel(f"{where}: card names unknown bridge {bridge_id!r}")
    row = repo.get(session, bridge_id, version)
    if row is not None:
        if row.sha256 != sha:
            raise InvalidModel(
                f"model {bridge_id}/{version}: sha256 {sha} differs from the "
                f"registered {row.sha256}; a registered version is immutable, export the "
                "changed model as a new version")
        return row
    row = ModelRow(bridge_id=bridge_id, version=version, registered_at=utcnow(),
                   path=str(model_dir.resolve()), sha256=sha, card=card.data)
    repo.add(session, row)
    bump(session)
    session.commit()
    return row


def _relative(model_dir: Path) -> str:
    """``<bridge>/<version>`` of a model directory (its two last parts), no server path."""
    return "/".join(model_dir.parts[-2:])


def stored_card(row: ModelRow) -> Card | None:
    """The registered card of ``row`` parsed, ``None`` if it is not a valid v2 card."""
    try:
        return parse_card(row.card, f"model {row.bridge_id}/{row.version}")
    except InvalidModel:
        return None


def gate_refusal(row: ModelRow) -> str | None:
    """Why ``row`` may not be activated (its card records no passed gate), else ``None``."""
    card = stored_card(row)
    model_id = f"{row.bridge_id}/{row.version}"
    if card is None:
        return f"model {model_id} has no valid schema-version-2 card"
    if card.gate is None:
        return (f"model {model_id} was not activated: its card records no activation gate "
                "(no validation campaign was checked)")
    if not card.gate.passed:
        reasons = "; ".join(card.gate.reasons) or "no reason recorded"
        return f"model {model_id} was not activated: its activation gate failed ({reasons})"
    return None


def scan(session: Session, models_dir: Path) -> list[str]:
    """Register every ``<models_dir>/<bridge>/<version>/card.json``; returns problems found."""
    problems = []
    for card in sorted(models_dir.glob("*/*/card.json")):
        try:
            register_dir(session, card.parent)
        except (InvalidModel, SQLAlchemyError) as exc:  # a bad card never stops the service
            session.rollback()
            reason = exc.detail if isinstance(exc, InvalidModel) else type(exc).__name__
            log.error("model refused: %s", reason)
            audit("model.refused", model=_relative(card.parent), reason=reason)
            problems.append(reason)
    return problems


def load_active(session: Session, rt: Runtime) -> None:
    """Load each bridge's recorded active model; with none recorded, activate the newest
    version (numeric order) whose card records a passed activation gate.

    A version whose gate is missing or failed is registered but never activated on its own.
    """
    for bridge in bridge_repo.all_rows(session):
        if bridge.active_model_version:
            wanted = [bridge.active_model_version]
        else:
            ordered = sorted(repo.of_bridge(session, bridge.id),
                             key=lambda r: version_key(r.version), reverse=True)
            wanted = []
            for row in ordered:
                refusal = gate_refusal(row)
                if refusal is None:
                    wanted.append(row.version)
                else:
                    log.warning("not auto-activating %s/%s: %s", bridge.id, row.version, refusal)
        for version in wanted:
            try:
                activate(session, rt, bridge.id, version, require_gate=False)
                break
            except (InvalidModel, NotFound, Conflict) as exc:
                session.rollback()
                log.error("cannot load %s/%s: %s", bridge.id, version, exc.detail)


def _out(row: ModelRow, rt: Runtime, with_card: bool) -> ModelOut:
    active = rt.models.peek(row.bridge_id)
    card = stored_card(row)
    gate = card.gate if card is not None else None
    return ModelOut(
        bridge_id=row.bridge_id,
        version=row.version,
        model_id=f"{row.bridge_id}/{row.version}",
        active=active is not None and active.version == row.version,
        sha256=row.sha256,
        registered_at=row.registered_at,
        features=[f["name"] for f in row.card["features"]],
        outputs=[o["name"] for o in row.card["outputs"]],
        gate_passed=None if gate is None else gate.passed,
        gate_reasons=[] if gate is None else list(gate.reasons),
        activatable=gate_refusal(row) is None,
        card=row.card if with_card else None,
    )


def list_models(session: Session, rt: Runtime, bridge_id: str) -> list[ModelOut]:
    """Every registered version of a bridge, oldest version first."""
    rt.bridge(bridge_id)
    rows = repo.of_bridge(session, bridge_id)
    return [_out(r, rt, False) for r in sorted(rows, key=lambda r: version_key(r.version))]


def get_model(session: Session, rt: Runtime, bridge_id: str, version: str) -> ModelOut:
    """One version with its card."""
    rt.bridge(bridge_id)
    row = repo.get(session, bridge_id, version)
    if row is None:
        raise NotFound(f"model {bridge_id}/{version} not found")
    return _out(row, rt, True)


def activate(
    session: Session, rt: Runtime, bridge_id: str, version: str, require_gate: bool = True
) -> ModelOut:
    """Load, verify and warm a version, record it as active, then swap it in.

    The old model keeps serving until the swap; any failure leaves it active.

    Parameters
    ----------
    require_gate
        Refuse a version whose card records no passed activation gate (admin activation);
        only the start-up reload of an already recorded active version skips this.

    Raises
    ------
    NotFound
        Unknown bridge or version.
    Conflict
        The card's activation gate is missing or failed.
    InvalidModel
        The file's sha256 differs from the card or the registration, or it cannot run.
    """
    row = repo.get(session, bridge_id, version)
    bridge = bridge_repo.get(session, bridge_id)
    if row is None or bridge is None:
        raise NotFound(f"model {bridge_id}/{version} not found")
    refusal = gate_refusal(row) if require_gate else None
    if refusal is not None:
        raise Conflict(refusal)
    with rt.cache_lock, rt.models.activation_lock:
        try:
            model = load_verified(row, rt.settings.onnx_threads)
        except InvalidModel as exc:
            audit("model.refused", model=f"{bridge_id}/{version}", reason=exc.detail)
            raise
        bridge.active_model_version = version
        bridge.updated_at = utcnow()
        bump(session)
        session.commit()
        rt.models.swap(model)
        rt.bridges[bridge_id] = to_out(bridge)
    audit("model.activated", bridge_id=bridge_id, version=version, sha256=row.sha256)
    return _out(row, rt, True)


def load_verified(row: ModelRow, threads: int) -> Surrogate:
    """Load and warm the registered model of ``row`` after checking its file is the one
    registered.

    Raises
    ------
    InvalidModel
        The file changed since registration, names another model or cannot run (the message
        names the model, not the server's path).
    """
    model_id = f"{row.bridge_id}/{row.version}"
    try:
        model = Surrogate(Path(row.path), threads=threads)
    except InvalidModel as exc:
        raise InvalidModel(f"model {model_id}: "
                           + exc.detail.replace(row.path, model_id)) from None
    if model.sha256 != row.sha256:
        raise InvalidModel(f"model {model_id}: the model file changed since registration "
                           f"(sha256 {model.sha256}, registered {row.sha256})")
    if (model.bridge_id, model.version) != (row.bridge_id, row.version):
        raise InvalidModel(f"model {model_id}: its card names {model.model_id}")
    return model
