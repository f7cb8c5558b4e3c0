"""The card contract: app reads what simcore writes, with simcore's schema and vocabulary.

app never imports simcore; this test is where both sides meet.
"""

from __future__ import annotations

import dataclasses
import json
from typing import Any, get_args

import pytest

from app import vocab
from app.surrogate import CARD_SCHEMA_FILE, CARD_SCHEMA_VERSION, read_card
from simcore.surrogate import card as simcore_card
from tests.app.modelfactory import exported


def _plain(value: Any) -> Any:
    """Dataclasses to dicts, tuples to lists (the JSON shape of a pydantic dump)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)
                if f.name != "data"}
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    return value


@pytest.mark.parametrize("gate", ["passed", "failed", None])
def test_card_written_by_simcore_is_read_back_identically(gate: str | None) -> None:
    path = exported("paper-23m", 6, 0, gate)  # as simcore's write_artifact wrote it
    text = (path / "card.json").read_text(encoding="utf-8")
    written = simcore_card.ModelCard.model_validate_json(text)
    parsed = read_card(path)
    assert _plain(parsed) == written.model_dump(mode="json"), "every card field equal"
    assert parsed.data == json.loads(text)
    assert parsed.gate_passed is (gate == "passed")
    assert parsed.schema_version == CARD_SCHEMA_VERSION == simcore_card.CARD_SCHEMA_VERSION


def test_committed_schema_equals_simcore_card_schema() -> None:
    committed = json.loads(CARD_SCHEMA_FILE.read_text(encoding="utf-8"))
    assert json.dumps(committed, sort_keys=True, indent=2) == json.dumps(
        simcore_card.card_json_schema(), sort_keys=True, indent=2
    ), "regenerate app/model_card.schema.json with `python -m simcore card-schema`"


def test_vocabularies_equal_simcore_card_literals() -> None:
    assert get_args(vocab.FeatureName) == get_args(simcore_card.FeatureName)
    assert get_args(vocab.OutputName) == get_args(simcore_card.OutputName)
    assert get_args(vocab.ReferenceName) == get_args(simcore_card.ReferenceName)
    assert vocab.KNOWN_FEATURES == set(get_args(simcore_card.FeatureName))
    assert vocab.KNOWN_OUTPUTS == set(get_args(simcore_card.OutputName))
