"""A trained surrogate on disk: the data-only bundle that ``train`` hands to ``export``.

One ``.npz`` (:func:`numpy.savez`, read with ``allow_pickle=False``: loading runs no code and
does not depend on the class layout), ``bundle_format`` 1:

- ``metadata``: a 0-d string array holding the JSON of
  :meth:`~simcore.surrogate.training.TrainedSurrogate.to_state` (features, outputs, metrics,
  hyper-parameters, dataset provenance, bridge, units, ranges, the estimator's parameters,
  physics constants and output models) plus ``bundle_format`` and ``simcore_version``; each
  array of the state stands there as ``{"array": NAME}``;
- ``NAME``: each such float64 array (network weights and biases, min-max scalings, power laws,
  clip bounds, the surrogate errors), named by its path in the state, e.g.
  ``estimator/models/0/mean/w1``.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from simcore import __version__
from simcore.surrogate.training import TrainedSurrogate

#: Version of the layout above; :func:`load_bundle` reads this one only.
BUNDLE_FORMAT = 1
#: Entry holding the JSON metadata.
METADATA = "metadata"
_NOT_A_BUNDLE = ("is not a surrogate bundle (the .npz that `simcore train` writes; "
                 "pickled bundles of older versions are not read: train again)")


def save_bundle(trained: TrainedSurrogate, path: Path) -> None:
    """Write ``trained`` to ``path`` (the name is kept as given, ``.npz`` recommended)."""
    arrays: dict[str, np.ndarray] = {}
    state = _take_arrays(trained.to_state(), "", arrays)
    metadata = {"bundle_format": BUNDLE_FORMAT, "simcore_version": __version__, **state}
    with open(path, "wb") as handle:
        np.savez(handle, allow_pickle=False, **{METADATA: np.array(json.dumps(metadata))},
                 **arrays)


def load_bundle(path: Path) -> TrainedSurrogate:
    """The trained surrogate saved at ``path`` by :func:`save_bundle`.

    Raises
    ------
    ValueError
        Naming ``path``: unreadable, not such a bundle, a missing or unknown
        ``bundle_format``, a missing array or an incomplete state.
    """
    entries = _read_npz(Path(path))
    text = entries.pop(METADATA, None)
    if text is None or text.dtype.kind != "U" or text.ndim != 0:
        raise ValueError(f"{path} {_NOT_A_BUNDLE}: no {METADATA!r} JSON entry")
    try:
        metadata = json.loads(str(text[()]))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{path}: the bundle's metadata is not valid JSON: {exc.msg}") from None
    if not isinstance(metadata, dict):
        raise ValueError(f"{path}: the bundle's metadata is not a JSON object")
    version = metadata.pop("bundle_format", None)
    if version is None:
        raise ValueError(f"{path}: the bundle's metadata has no bundle_format")
    if version != BUNDLE_FORMAT:
        raise ValueError(f"{path}: unknown bundle_format {version!r} (this simcore reads "
                         f"{BUNDLE_FORMAT}; train again)")
    metadata.pop("simcore_version", None)
    state = _put_arrays(metadata, entries, path)
    try:
        return TrainedSurrogate.from_state(state)
    except KeyError as exc:
        raise ValueError(f"{path}: the bundle lacks the entry {exc}") from None
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{path}: invalid bundle: {exc}") from None


def _read_npz(path: Path) -> dict[str, np.ndarray]:
    """Every entry of the ``.npz`` at ``path``, read without unpickling."""
    try:
        archive = np.load(path, allow_pickle=False)
    except OSError as exc:
        raise ValueError(f"cannot read bundle {path}: {exc.strerror or exc}") from exc
    except (ValueError, EOFError, zipfile.BadZipFile) as exc:
        raise ValueError(f"{path} {_NOT_A_BUNDLE}") from exc
    if not isinstance(archive, np.lib.npyio.NpzFile):
        raise ValueError(f"{path} {_NOT_A_BUNDLE}: it holds a single array")
    with archive:
        entries = {}
        for name in archive.files:
            try:
                entries[name] = archive[name]
            except ValueError:
                raise ValueError(f"{path}: bundle entry {name!r} is not plain data") from None
            except (OSError, EOFError, zipfile.BadZipFile) as exc:
                raise ValueError(f"{path}: bundle entry {name!r} is corrupt ({exc})") from None
    return entries


def _take_arrays(value: Any, name: str, arrays: dict[str, np.ndarray]) -> Any:
    """``value`` with every array moved to ``arrays`` and replaced by ``{"array": path}``."""
    if isinstance(value, np.ndarray):
        arrays[name] = value
        return {"array": name}
    if isinstance(value, dict):
        return {key: _take_arrays(item, f"{name}/{key}" if name else key, arrays)
                for key, item in value.items()}
    if isinstance(value, list | tuple):
        return [_take_arrays(item, f"{name}/{i}", arrays) for i, item in enumerate(value)]
    return value


def _put_arrays(value: Any, arrays: dict[str, np.ndarray], path: Path) -> Any:
    """Inverse of :func:`_take_arrays`; a ValueError naming ``path`` for a missing array."""
    if isinstance(value, dict):
        if value.keys() == {"array"}:
            name = value["array"]
            if not isinstance(name, str) or name not in arrays:
                raise ValueError(f"{path}: the bundle lacks the array {name!r}")
            return arrays[name]
        return {key: _put_arrays(item, arrays, path) for key, item in value.items()}
    if isinstance(value, list):
        return [_put_arrays(item, arrays, path) for item in value]
    return value


__all__ = ["BUNDLE_FORMAT", "METADATA", "load_bundle", "save_bundle"]
