"""docs/config.md lists every passage config key and every service setting exactly as the code
has them: the same keys, defaults, bounds (each one enforced), choices and nullability."""

import json
import re
import types
import typing
from pathlib import Path
from typing import Any

import annotated_types
import pytest
from pydantic import BaseModel, ValidationError
from pydantic.fields import FieldInfo
from pydantic_core import to_jsonable_python

from app.settings import Settings
from simcore.config import TRAIN_MODELS, PassageConfig, TrainBase

DOC = Path(__file__).resolve().parents[1] / "docs" / "config.md"
PASSAGE_HEADING = "## Passage config"
SETTINGS_HEADING = "## Service settings"
#: annotated_types constraint -> the operator docs/config.md writes for it.
BOUND_OPERATORS = ((annotated_types.Gt, "gt", ">"), (annotated_types.Ge, "ge", ">="),
                   (annotated_types.Lt, "lt", "<"), (annotated_types.Le, "le", "<="))
#: Word of the allowed column that means "may be none": JSON null, or an unset variable.
NONE_WORD = {PASSAGE_HEADING: "`null`", SETTINGS_HEADING: "unset"}


class DocRow(typing.NamedTuple):
    default: str
    allowed: str


def doc_tables(heading: str) -> dict[str, DocRow]:
    """``{key: row}`` of every table row under ``heading`` (up to the next ``## ``)."""
    text = DOC.read_text()
    start = text.index(heading)
    end = text.find("\n## ", start + 1)
    rows = {}
    for line in text[start:end if end >= 0 else None].splitlines():
        cells = [c.strip() for c in re.split(r"(?<!\\)\|", line)[1:-1]]
        if len(cells) == 5 and cells[0].startswith("`"):
            key = cells[0].strip("`")
            assert key not in rows, f"{key} listed twice in {DOC.name}"
            rows[key] = DocRow(default=cells[2], allowed=cells[3])
    return rows


def passage_fields() -> dict[str, tuple[FieldInfo, Any]]:
    """``{dotted key: (field, default as JSON)}`` of every leaf of :class:`PassageConfig`."""
    out = {}

    def walk(model: type[BaseModel], prefix: str, defaults: dict[str, Any]) -> None:
        for name, info in model.model_fields.items():
            annotation = info.annotation
            if isinstance(annotation, type) and issubclass(annotation, BaseModel):
                walk(annotation, f"{prefix}{name}.", defaults[name])
            elif name == "train":  # the union of the train models: each one's keys
                for member in reversed(TRAIN_MODELS.values()):
                    walk(member, f"{prefix}{name}.", member().model_dump(mode="json"))
                out[f"{prefix}train.model"] = (TrainBase.model_fields["model"], "car31")
            elif prefix + name not in out:
                out[prefix + name] = (info, defaults.get(name))  # spans_m: dumped if set

    walk(PassageConfig, "", PassageConfig().model_dump(mode="json"))
    return out


def env_name(name: str, info: FieldInfo) -> str:
    alias = info.validation_alias or info.alias
    prefix = Settings.model_config.get("env_prefix", "")
    return alias.upper() if isinstance(alias, str) else (prefix + name).upper()


def settings_fields() -> dict[str, tuple[FieldInfo, Any]]:
    """``{ENV_NAME: (field, default as JSON)}`` of every service setting."""
    return {env_name(name, info): (info, to_jsonable_python(
                info.get_default(call_default_factory=True)))
            for name, info in Settings.model_fields.items()}


FIELDS = {PASSAGE_HEADING: passage_fields(), SETTINGS_HEADING: settings_fields()}
CASES = [(heading, key) for heading, fields in FIELDS.items() for key in fields]


def snippets(cell: str) -> list[str]:
    return re.findall(r"`([^`]*)`", cell)


def code_bounds(info: FieldInfo) -> set[tuple[str, float]]:
    return {(op, float(getattr(meta, attr))) for meta in info.metadata
            for cls, attr, op in BOUND_OPERATORS if isinstance(meta, cls)}


def doc_bounds(allowed: str) -> set[tuple[str, float]]:
    found = (re.fullmatch(r"(>=|<=|>|<) (\S+)", s) for s in snippets(allowed))
    return {(m[1], float(json.loads(m[2]))) for m in found if m}


def members(info: FieldInfo) -> tuple[Any, ...]:
    """The annotation's union members (the annotation itself when it is no union)."""
    args = typing.get_args(info.annotation)
    union = typing.get_origin(info.annotation) in (typing.Union, types.UnionType)
    return args if union else (info.annotation,)


def code_choices(info: FieldInfo) -> set[str]:
    return {str(value) for member in members(info)
            if typing.get_origin(member) is typing.Literal for value in typing.get_args(member)}


def rejected(heading: str, key: str, value: float) -> bool:
    """Whether the code refuses ``value`` for ``key``, with the error located at ``key``."""
    try:
        if heading == PASSAGE_HEADING:
            *sections, name = key.split(".")
            data: dict[str, Any] = {name: value}
            owner = next((m for m, c in TRAIN_MODELS.items() if name in c.model_fields), None)
            if sections == ["train"] and name != "model" and owner is not None:
                data["model"] = owner  # the key's own train model
            for section in reversed(sections):
                data = {section: data}
            PassageConfig.model_validate(data)
        else:
            field = next(n for n, i in Settings.model_fields.items() if env_name(n, i) == key)
            Settings(_env_file=None, **{field: value})
    except ValidationError as exc:
        path = tuple(key.split(".")) if heading == PASSAGE_HEADING else (field,)
        return any(tuple(p for p in e["loc"] if p not in TRAIN_MODELS)[:len(path)] == path
                   for e in exc.errors())
    return False


def beyond(op: str, bound: float, integer: bool) -> float:
    """The nearest value on the wrong side of ``op bound``."""
    step = 1.0 if integer else max(abs(bound), 1.0) * 1e-6
    value = {">": bound, "<": bound, ">=": bound - step, "<=": bound + step}[op]
    return int(value) if integer else value


@pytest.mark.parametrize("heading", FIELDS)
def test_doc_lists_exactly_the_keys_of_the_code(heading):
    documented, actual = set(doc_tables(heading)), set(FIELDS[heading])
    assert not actual - documented, (
        f"missing in {DOC.name} {heading}: {sorted(actual - documented)}")
    assert not documented - actual, (
        f"listed in {DOC.name} {heading} but not in the code: {sorted(documented - actual)}")


@pytest.mark.parametrize("heading,key", CASES, ids=[key for _, key in CASES])
def test_key_is_documented_as_in_the_code(heading, key):
    row = doc_tables(heading).get(key)
    if row is None:
        pytest.skip("not listed: reported by test_doc_lists_exactly_the_keys_of_the_code")
    info, default = FIELDS[heading][key]
    none_word = NONE_WORD[heading]

    if row.default == "unset":
        shown: Any = None
    else:
        first = snippets(row.default)[0]
        raw_text = heading == SETTINGS_HEADING and isinstance(default, str)
        shown = first if raw_text else json.loads(first)  # settings: as in the environment
    assert shown == default, f"{key}: default {row.default} in {DOC.name}, {default!r} in code"

    bounds = doc_bounds(row.allowed)
    assert code_bounds(info) <= bounds, (
        f"{key}: bounds {sorted(code_bounds(info))} of the code, {row.allowed} in {DOC.name}")
    integer = int in members(info)
    for op, bound in sorted(bounds):
        assert rejected(heading, key, beyond(op, bound, integer)), (
            f"{key}: {DOC.name} says {op} {bound:g}, the code accepts "
            f"{beyond(op, bound, integer)!r}")

    listed = {s[1:-1] for s in snippets(row.allowed) if s.startswith('"')}
    assert listed == code_choices(info), f"{key}: choices {row.allowed} in {DOC.name}"
    assert (none_word in row.allowed) == (type(None) in members(info)), (
        f"{key}: {DOC.name} {'lists' if none_word in row.allowed else 'lacks'} {none_word}")
