"""Retrain worker targets for the tests, injected through ``Settings.retrain_target``.

Every target has the signature of ``simcore.retrain.retrain`` (the keyword arguments the
service passes) and runs in the spawned worker process, so simcore is imported lazily.

- :func:`retrain_small` builds a small real model (``tests.app.modelfactory.build_model``)
  whose card records a passed gate, in about a second (after importing simcore's surrogate
  stack, seconds more); within one test session a worker copies the model an earlier worker
  built for the same bridge and seed instead (:data:`READY_MODELS_ENV`);
- :func:`retrain_slow` does the same after about 3 s of reported progress;
- :func:`retrain_failing` raises a plain ``RuntimeError``;
- :func:`retrain_corrupt` writes a card whose sha256 does not match its ONNX file;
- :func:`retrain_tiny` is a REAL tiny retrain: a predictive surrogate trained on the first
  40 passages of the committed car31 campaign, checked by simcore's REAL activation gate on
  the committed 300-passage fresh set against the bridge's active model; it raises
  ``GateRejected`` (40 passages cannot earn activation) and writes nothing;
- :func:`retrain_cheap` is ``simcore.retrain.retrain`` itself with cheap passages (a
  moving-force 2-car train, dt 2 ms, 4 modes) on one core, or on a Dask cluster;
- :func:`retrain_long` runs a real campaign of 10 000 cheap passages on a pool of 2 processes
  (minutes), for tests that stop or kill the service while it runs;
- :func:`retrain_dies` starts a process pool, then exits with ``os._exit(3)`` (the pool
  worker keeps the result pipe open); :func:`retrain_killed` kills itself with SIGKILL;
  :func:`retrain_hangs` raises while its pool still runs a task, so its process cannot exit.
"""

from __future__ import annotations

import json
import os
import signal
import time
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

from tests.app.modelfactory import build_model, install_copy

REPO = Path(__file__).resolve().parents[2]
#: Committed car31 campaigns of bridge paper-23m (``make paper-model``).
DATASETS = REPO / "models" / "paper-23m" / "datasets"
#: Training campaign of the shipped model; :func:`retrain_tiny` keeps its first rows.
POOL = DATASETS / "envelope-n2000-seed1.csv"
#: Fresh passages (seeds the pool never saw): the validation set of :func:`retrain_tiny`.
FRESH = DATASETS / "envelope-n300-seed102.csv"
#: Training passages of :func:`retrain_tiny`.
TINY_ROWS = 40
#: Real physics, cheap (``tests/surrogate/conftest.py``): constant axle loads of a 2-car train,
#: coarse time step, few modes.
CHEAP_BASE: dict[str, Any] = {
    "train": {"model": "moving_force", "n_cars": 2},
    "solver": {"dt_s": 2e-3, "n_modes": 4},
}
#: Environment variable naming a directory of models built by :func:`retrain_small`
#: (``<bridge_id>/<seed>/``), set for the test session (``tests/app/conftest.py``) and
#: inherited by the spawned workers.
READY_MODELS_ENV = "BRIDGESAFE_TEST_READY_MODELS"
Progress = Callable[[float, str], None] | None


def retrain_small(bridge_id: str, bridge: dict[str, Any], plan: str, n_samples: int, seed: int,
                  models_dir: Path, version: str, progress: Progress = None,
                  active_model_dir: Path | None = None) -> Path:
    """A small real model with a passed gate, written as ``bridge_id/version``."""
    if progress is not None:
        progress(0.1, f"campaign of {n_samples} samples")
    ready_root = os.environ.get(READY_MODELS_ENV)
    ready = Path(ready_root) / bridge_id / str(seed) if ready_root else None
    if ready is not None and ready.is_dir():
        out = install_copy(ready, models_dir, bridge_id, version)
    else:
        out = build_model(models_dir, bridge_id, version, n_outputs=6, seed=seed)
        if ready is not None:
            try:
                install_copy(out, ready.parent.parent, bridge_id, ready.name)
            except OSError:  # a worker that built the same model at the same time won
                pass
    if progress is not None:
        progress(1.0, "exported")
    return out


def retrain_slow(bridge_id: str, bridge: dict[str, Any], plan: str, n_samples: int, seed: int,
                 models_dir: Path, version: str, progress: Progress = None,
                 active_model_dir: Path | None = None) -> Path:
    """:func:`retrain_small` after about 3 s of progress reports."""
    for step in range(30):
        time.sleep(0.1)
        if progress is not None:
            progress(0.02 * step, "simulating")
    return retrain_small(bridge_id, bridge, plan, n_samples, seed, models_dir, version,
                         progress, active_model_dir)


def retrain_failing(bridge_id: str, bridge: dict[str, Any], plan: str, n_samples: int,
                    seed: int, models_dir: Path, version: str, progress: Progress = None,
                    active_model_dir: Path | None = None) -> Path:
    """Fails like a crashed campaign."""
    if progress is not None:
        progress(0.1, f"campaign of {n_samples} samples")
    raise RuntimeError("simulated campaign failure")


def retrain_corrupt(bridge_id: str, bridge: dict[str, Any], plan: str, n_samples: int,
                    seed: int, models_dir: Path, version: str, progress: Progress = None,
                    active_model_dir: Path | None = None) -> Path:
    """A model whose card's sha256 does not match its ONNX file."""
    out = retrain_small(bridge_id, bridge, plan, n_samples, seed, models_dir, version,
                        progress, active_model_dir)
    card = json.loads((out / "card.json").read_text())
    card["onnx"]["sha256"] = "f" * 64
    (out / "card.json").write_text(json.dumps(card))
    return out


def tiny_dataset(work: Path) -> Path:
    """The first :data:`TINY_ROWS` passages of :data:`POOL` with its sidecar, under ``work``."""
    rows = POOL.read_text(encoding="utf-8").splitlines()
    work.mkdir(parents=True, exist_ok=True)
    small = work / f"tiny-n{TINY_ROWS}.csv"
    small.write_text("\n".join(rows[: TINY_ROWS + 1]) + "\n", encoding="utf-8")
    small.with_suffix(".json").write_text(
        POOL.with_suffix(".json").read_text(encoding="utf-8"), encoding="utf-8"
    )
    return small


def retrain_tiny(bridge_id: str, bridge: dict[str, Any], plan: str, n_samples: int, seed: int,
                 models_dir: Path, version: str, progress: Progress = None,
                 active_model_dir: Path | None = None) -> Path:
    """Train on 40 committed car31 passages, gate on 300 fresh ones; export only if it passes.

    Raises
    ------
    GateRejected
        When the real gate refuses the candidate (it does: 40 passages are far too few).
    """
    from simcore.surrogate.artifact import write_artifact
    from simcore.surrogate.gate import GateRejected, check
    from simcore.surrogate.training import train_surrogate

    report = progress or (lambda fraction, message: None)
    small = tiny_dataset(Path(models_dir) / bridge_id / ".campaigns" / f"tiny-{version}")
    report(0.5, f"training on {TINY_ROWS} committed passages")
    trained = train_surrogate(small, hyperparameters={"max_epochs": 100}, seed=seed)
    report(0.9, "checking the candidate on the fresh passages")
    result = check(trained, FRESH, active_model_dir)
    if not result.passed:
        raise GateRejected(result)
    target = write_artifact(trained, Path(models_dir), bridge_id, version,
                            description="tiny retrain (tests)", gate=result)
    report(1.0, f"exported {target}")
    return target


def retrain_cheap(bridge_id: str, bridge: dict[str, Any], plan: str, n_samples: int, seed: int,
                  models_dir: Path, version: str, progress: Progress = None,
                  active_model_dir: Path | None = None, scheduler: str | None = None) -> Path:
    """``simcore.retrain.retrain`` with the service's arguments, cheap passages, one core
    (or the Dask cluster at ``scheduler``)."""
    from simcore.retrain import retrain

    return retrain(bridge_id, bridge, plan, n_samples, seed, models_dir, version,
                   progress=progress, workers=1, scheduler=scheduler,
                   active_model_dir=active_model_dir, base_config=CHEAP_BASE)


def retrain_long(bridge_id: str, bridge: dict[str, Any], plan: str, n_samples: int, seed: int,
                 models_dir: Path, version: str, progress: Progress = None,
                 active_model_dir: Path | None = None) -> Path:
    """The campaign of a retrain (simcore's ``run_campaign``, 2 pool processes) on 10 000
    cheap passages: minutes; imports no more than the campaign needs."""
    from simcore.montecarlo.campaign import run_campaign
    from simcore.montecarlo.plans import PlanSpec

    base = {**CHEAP_BASE, "bridge": bridge}
    work = Path(models_dir) / bridge_id / ".campaigns" / f"long-{version}"
    run_campaign(PlanSpec(plan, 10_000, seed), base, work / "campaign.csv", workers=2,
                 progress_bar=False, progress=progress)
    raise AssertionError("a 10 000-passage campaign is meant to be stopped before its end")


def retrain_dies(bridge_id: str, bridge: dict[str, Any], plan: str, n_samples: int, seed: int,
                 models_dir: Path, version: str, progress: Progress = None,
                 active_model_dir: Path | None = None) -> Path:
    """Dies mid-campaign, its pool worker alive and holding the worker's inherited pipes."""
    pool = ProcessPoolExecutor(max_workers=1)
    pool.submit(time.sleep, 0.01).result()  # the pool process now exists
    if progress is not None:
        progress(0.1, "campaign running")
    time.sleep(1.0)
    os._exit(3)


def retrain_killed(bridge_id: str, bridge: dict[str, Any], plan: str, n_samples: int,
                   seed: int, models_dir: Path, version: str, progress: Progress = None,
                   active_model_dir: Path | None = None) -> Path:
    """Killed by a signal (as by the OOM killer)."""
    if progress is not None:
        progress(0.1, "campaign running")
    time.sleep(1.0)
    os.kill(os.getpid(), signal.SIGKILL)
    raise AssertionError("unreachable")


def retrain_hangs(bridge_id: str, bridge: dict[str, Any], plan: str, n_samples: int, seed: int,
                  models_dir: Path, version: str, progress: Progress = None,
                  active_model_dir: Path | None = None) -> Path:
    """Fails while a pool task runs on for an hour: the worker reports the error, then its exit
    waits for the pool."""
    pool = ProcessPoolExecutor(max_workers=1)
    pool.submit(time.sleep, 3600)
    time.sleep(1.0)
    raise RuntimeError("campaign failed, its pool still busy")
