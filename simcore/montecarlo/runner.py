"""Evaluate samples in parallel: in-process, local processes, or a Dask cluster.

The unit of work is :func:`evaluate_sample`, a top-level function so that it pickles to
process-pool and Dask workers. It never raises for a failing passage: the row carries
``status = "failed"`` and the error, and the campaign goes on.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Iterator, Mapping
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import asdict
from typing import Any

from simcore.montecarlo.plans import Sample
from simcore.montecarlo.schema import ERROR_COLUMN, EXCLUDED_SUMMARY_KEYS


def sample_config(base: Mapping[str, Any], sample: Sample) -> dict[str, Any]:
    """The passage-config dict of one sample: ``base`` with the sample's values set."""
    config = {
        key: dict(value) if isinstance(value, Mapping) else value for key, value in base.items()
    }
    config["bridge"] = {
        **config.get("bridge", {}),
        "elastic_modulus_pa": sample.elastic_modulus_pa,
        "damping_ratio": sample.damping_ratio,
    }
    config["train"] = {**config.get("train", {}), "carbody_mass_kg": sample.carbody_mass_kg}
    config["irregularity"] = {**config.get("irregularity", {}), "seed": sample.irregularity_seed}
    config["speed_kmh"] = sample.speed_kmh
    return config


def evaluate_sample(base: Mapping[str, Any], sample: Sample) -> tuple[dict[str, Any], float | None]:
    """Run one passage; return its dataset row and wall time [s] (None if it failed).

    The row holds the sample's inputs and the scalar entries of the passage summary (lists and
    dicts such as residual histories are left out). A passage whose wheel lifts off stays
    ``status = "ok"`` with ``wheel_lift_off = True`` (its maxima are the linear model's answer;
    :func:`simcore.montecarlo.campaign.run_campaign` counts such rows). Never raises for a
    failed passage: the row then has ``status = "failed"`` and the error.
    """
    from simcore.config import PassageConfig
    from simcore.passage import run_passage

    row: dict[str, Any] = asdict(sample)
    try:
        summary = run_passage(PassageConfig.model_validate(sample_config(base, sample))).summary()
    except Exception as exc:  # a failed sample is data, not a crash of the campaign
        message = " ".join(str(exc).split())
        row.update(status="failed", **{ERROR_COLUMN: f"{type(exc).__name__}: {message}"})
        return row, None
    scalars = {
        key: value
        for key, value in summary.items()
        if key not in EXCLUDED_SUMMARY_KEYS and isinstance(value, int | float | str | bool)
    }
    row = {**scalars, **row, "status": "ok", ERROR_COLUMN: ""}
    wall_time = summary.get("wall_time_s")
    return row, float(wall_time) if isinstance(wall_time, int | float) else None


def default_workers() -> int:
    """All cores available to this process."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def evaluate(
    base: Mapping[str, Any],
    samples: Iterable[Sample],
    workers: int | None = None,
    scheduler: str | None = None,
) -> Iterator[tuple[dict[str, Any], float | None]]:
    """Yield ``(row, wall_time_s)`` of each of ``samples`` as it finishes (completion order).

    Parameters
    ----------
    base : mapping
        Partial passage config shared by all samples.
    samples : iterable of Sample
        What to evaluate.
    workers : int or None
        Local worker processes; None uses all cores, 1 runs in this process.
    scheduler : str or None
        Address of a Dask distributed scheduler (e.g. ``tcp://host:8786``); overrides
        ``workers``. Needs the optional ``cluster`` extra (``distributed``).
    """
    samples = list(samples)
    if scheduler is not None:
        yield from _evaluate_dask(base, samples, scheduler)
        return
    n_workers = default_workers() if workers is None else workers
    if n_workers < 1:
        raise ValueError("workers must be >= 1")
    if n_workers == 1 or len(samples) <= 1:
        for sample in samples:
            yield evaluate_sample(base, sample)
        return
    with ProcessPoolExecutor(
        max_workers=min(n_workers, len(samples)), initializer=_one_blas_thread
    ) as pool:
        futures = [pool.submit(evaluate_sample, base, sample) for sample in samples]
        try:
            for future in as_completed(futures):
                yield future.result()
        finally:
            for future in futures:
                future.cancel()


def _one_blas_thread() -> None:
    """Worker initialiser: one process per core, so BLAS must not start threads of its own."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1, user_api="blas")


def _evaluate_dask(
    base: Mapping[str, Any], samples: list[Sample], scheduler: str
) -> Iterator[tuple[dict[str, Any], float | None]]:
    try:
        from distributed import Client
        from distributed import as_completed as dask_as_completed
    except ImportError as exc:
        raise RuntimeError(
            "--scheduler needs Dask distributed: pip install 'bridgesafe[cluster]'"
        ) from exc
    with Client(scheduler) as client:
        futures = [client.submit(evaluate_sample, base, s, pure=False) for s in samples]
        try:
            for future in dask_as_completed(futures):
                yield future.result()
        finally:
            client.cancel(futures)
