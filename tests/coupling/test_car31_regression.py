r"""Regression values of the default car31 passage (issue 13, item 5): every number it reports.

The default ``PassageConfig()`` (car31, 8 cars, 300 km/h, German low 1-80 m, seed 0, iterative,
dt 0.5 ms, 12 modes) is what ``python -m simcore passage '{}'`` runs. Every field of its
summary (indices, residuals, frequencies, bands, solver details; not the wall time) and, for
every history of :meth:`PassageResult.histories`, its shape, maximum magnitude, root-mean-square
and a dozen samples are compared with ``car31_default_passage.json``, recorded from main at
a21aec5 (before the issue-13 speed-up) with::

    .venv/bin/python -m tests.coupling.test_car31_regression \
        tests/coupling/car31_default_passage.json

Tolerance: 1e-9 relative for every float (:func:`rtol`), 1e-8 for the bridge's lateral
response; history samples also that fraction of the history's largest magnitude absolute (a
sample near a zero crossing has no meaningful relative error). The lateral displacement is
3.3 um, left over from the car's lateral modes, whose eigen-decomposition LAPACK rounds
differently on another CPU: recorded on the machine of 2026-12-17, it differs by 1.4e-9 on an
AMD EPYC (every other value by < 1e-9); a refactor on one machine changes it by < 1e-13.
Integers, booleans and strings are compared exactly. Refactorings and speed-ups must keep
these; a physics change must re-record the file and say why in docs/physics.md.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from simcore.config import PassageConfig
from simcore.passage import run_passage
from simcore.result import PassageResult

PINNED_FILE = Path(__file__).with_name("car31_default_passage.json")
RTOL = 1e-9
#: Tolerance of the bridge's lateral response, rounded differently by another CPU's LAPACK.
LATERAL_RTOL = 1e-8
#: Summary keys that are not results of the physics.
UNPINNED = ("wall_time_s",)
N_SAMPLES = 12


def load_pinned() -> dict[str, Any]:
    """The recorded values (see the module doc)."""
    return json.loads(PINNED_FILE.read_text())


def _sample_indices(flat: np.ndarray) -> list[int]:
    """Flat indices spread evenly over a history's nonzero entries."""
    nonzero = np.flatnonzero(flat)
    pick = np.linspace(0, nonzero.size - 1, min(N_SAMPLES, nonzero.size)).round()
    return [int(nonzero[int(i)]) for i in pick]


def record(result: PassageResult) -> dict[str, Any]:
    """The pinned values of ``result``: its summary and statistics/samples of every history."""
    summary = {k: v for k, v in result.summary().items() if k not in UNPINNED}
    histories: dict[str, Any] = {}
    for name, values in result.histories().items():
        flat = np.asarray(values, dtype=float).ravel()
        idx = _sample_indices(flat)
        histories[name] = {"shape": list(values.shape),
                           "max_abs": float(np.max(np.abs(flat))),
                           "rms": float(np.sqrt(np.mean(flat**2))),
                           "sample_index": idx, "sample": [float(flat[i]) for i in idx]}
    return {"produced_by": ("python -m tests.coupling.test_car31_regression FILE on main "
                            "a21aec5 (before the issue-13 speed-up); default PassageConfig()"),
            "summary": summary, "histories": histories}


def rtol(where: str) -> float:
    """Relative tolerance of the value named ``where`` (see the module doc)."""
    return LATERAL_RTOL if "lateral_displacement" in where else RTOL


def assert_same(actual: Any, expected: Any, where: str) -> None:
    """Recursive comparison: floats to :func:`rtol` relative, everything else exactly."""
    if isinstance(expected, dict):
        assert isinstance(actual, dict) and set(actual) == set(expected), (
            f"{where}: keys {sorted(actual) if isinstance(actual, dict) else actual} vs "
            f"{sorted(expected)}")
        for key in expected:
            assert_same(actual[key], expected[key], f"{where}.{key}")
    elif isinstance(expected, list):
        assert isinstance(actual, list | tuple) and len(actual) == len(expected), (
            f"{where}: {actual} vs {expected}")
        for i, (a, e) in enumerate(zip(actual, expected, strict=True)):
            assert_same(a, e, f"{where}[{i}]")
    elif isinstance(expected, float) and not isinstance(actual, bool):
        assert isinstance(actual, float | int), f"{where}: {actual!r} vs {expected!r}"
        tol = rtol(where)
        assert math.isclose(actual, expected, rel_tol=tol, abs_tol=0.0), (
            f"{where}: {actual!r} vs pinned {expected!r} (rel {tol})")
    else:
        assert actual == expected and type(actual) is type(expected), (
            f"{where}: {actual!r} vs pinned {expected!r}")


@pytest.fixture(scope="module")
def default_passage() -> PassageResult:
    return run_passage(PassageConfig())


@pytest.fixture(scope="module")
def pinned() -> dict[str, Any]:
    return load_pinned()


def test_every_summary_field_matches_the_pinned_value(default_passage, pinned):
    summary = {k: v for k, v in default_passage.summary().items() if k not in UNPINNED}
    assert_same(summary, pinned["summary"], "summary")


def test_every_history_matches_its_pinned_statistics_and_samples(default_passage, pinned):
    histories = default_passage.histories()
    assert set(histories) == set(pinned["histories"]), "the same histories"
    for name, exp in pinned["histories"].items():
        values = np.asarray(histories[name], dtype=float)
        assert list(values.shape) == exp["shape"], f"{name}: shape {values.shape}"
        flat = values.ravel()
        assert_same(float(np.max(np.abs(flat))), exp["max_abs"], f"{name}.max_abs")
        assert_same(float(np.sqrt(np.mean(flat**2))), exp["rms"], f"{name}.rms")
        tol = rtol(name)
        np.testing.assert_allclose(flat[exp["sample_index"]], exp["sample"], rtol=tol,
                                   atol=tol * exp["max_abs"], err_msg=f"{name} samples")


def test_the_pinned_file_is_what_record_produces(default_passage, pinned):
    """The recorder and the test see the same fields (a new output must be pinned too)."""
    fresh = record(default_passage)
    assert set(fresh["summary"]) == set(pinned["summary"]), "summary fields"
    assert set(fresh["histories"]) == set(pinned["histories"]), "history names"


if __name__ == "__main__":
    target = Path(sys.argv[1])
    target.write_text(json.dumps(record(run_passage(PassageConfig())), indent=1) + "\n")
    print(f"wrote {target}")
