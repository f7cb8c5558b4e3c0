"""Resumable Monte-Carlo campaigns: plan -> parallel passages -> dataset file with provenance."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from tqdm import tqdm

from simcore import __version__
from simcore.montecarlo.dataset import (
    Dataset,
    DatasetWriter,
    canonicalise,
    completed_ids,
    read_dataset,
    sidecar_path,
    write_sidecar,
)
from simcore.montecarlo.plans import PlanSpec, make_samples
from simcore.montecarlo.runner import evaluate
from simcore.montecarlo.schema import UNITS

FORMAT = "simcore-dataset"
FORMAT_VERSION = 1
Progress = Callable[[float, str], None]


class CampaignMismatchError(ValueError):
    """The dataset file belongs to a different campaign (plan, seed, size or base config)."""


@dataclass(frozen=True)
class CampaignResult:
    """Outcome of :func:`run_campaign`.

    Attributes
    ----------
    path : Path
        Dataset CSV.
    n_ok, n_failed : int
        Successful and failed samples in the file.
    n_lift_off : int
        Successful samples with a negative wheel load (``wheel_lift_off``): counted in
        ``n_ok`` and kept for training, but the linear wheel-rail contact is invalid there.
    n_evaluated : int
        Samples evaluated by this call (the rest were in the file already).
    complete : bool
        Whether every sample of the plan has a row.
    sha256 : str or None
        sha256 of the final CSV when complete.
    elapsed_s : float
        Wall time of this call.
    """

    path: Path
    n_ok: int
    n_failed: int
    n_lift_off: int
    n_evaluated: int
    complete: bool
    sha256: str | None
    elapsed_s: float

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {**self.__dict__, "path": str(self.path)}


def git_revision() -> str:
    """Git commit of the simcore source tree, ``+dirty`` if simcore has uncommitted changes.

    ``"unknown"`` outside a checkout.
    """
    package = Path(__file__).resolve().parents[1]

    def git(*args: str) -> str:
        return subprocess.run(
            ["git", *args], cwd=package, capture_output=True, text=True, timeout=10, check=True
        ).stdout.strip()

    try:
        revision = git("rev-parse", "HEAD")
        dirty = git("status", "--porcelain", "--untracked-files=no", "--", str(package))
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    return f"{revision}+dirty" if dirty else revision


def _canonical_hash(data: Any) -> str:
    return hashlib.sha256(json.dumps(data, sort_keys=True).encode()).hexdigest()


def run_campaign(
    spec: PlanSpec,
    base_config: Mapping[str, Any],
    path: Path,
    workers: int | None = None,
    scheduler: str | None = None,
    progress_bar: bool = True,
    progress: Progress | None = None,
) -> CampaignResult:
    """Evaluate every missing sample of ``spec`` and stream the rows to ``path``.

    Parameters
    ----------
    spec : PlanSpec
        Sampling plan, size and seed.
    base_config : mapping
        Partial passage config (JSON form) shared by all samples; the sampled fields
        (E, damping, car-body mass, speed, irregularity seed) are set per sample.
    path : Path
        Dataset CSV; its JSON sidecar is ``path.with_suffix(".json")``. If it exists from an
        interrupted run of the same campaign, only the missing samples are evaluated.
    workers : int or None
        Local processes (None: all cores; 1: in this process).
    scheduler : str or None
        Dask scheduler address instead of local processes.
    progress_bar : bool
        Show a tqdm bar (rate and ETA) on stderr.
    progress : callable or None
        Called as ``progress(fraction_done, message)`` after each sample.

    Raises
    ------
    CampaignMismatchError
        If ``path`` holds another campaign's data, or data without a sidecar.
    pydantic.ValidationError
        If ``base_config`` is not a valid (partial) passage config.
    """
    from simcore.config import PassageConfig

    started = time.perf_counter()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    resolved = PassageConfig.model_validate(dict(base_config)).model_dump(mode="json")
    config_hash = _canonical_hash(resolved)
    campaign_hash = _canonical_hash({"plan": spec.to_dict(), "config": resolved})
    meta = _initial_meta(spec, path, resolved, config_hash, campaign_hash)
    done = completed_ids(path)
    side = sidecar_path(path)
    if path.exists() and not side.exists():
        raise CampaignMismatchError(f"{path} exists without its sidecar {side.name}")
    if side.exists():
        previous = json.loads(side.read_text(encoding="utf-8"))
        if not isinstance(previous, dict) or previous.get("campaign_hash") != campaign_hash:
            raise CampaignMismatchError(
                f"{path} holds another campaign (plan, seed, n_samples or base config differ)"
            )
        meta["created_at"] = previous.get("created_at", meta["created_at"])
    write_sidecar(path, meta)
    missing = [s for s in make_samples(spec) if s.sample_id not in done]
    wall_times: list[float] = []
    bar = tqdm(
        total=spec.n_samples,
        initial=len(done),
        unit="sample",
        desc=f"{spec.plan} seed {spec.seed}",
        disable=not progress_bar,
        file=sys.stderr,
        smoothing=0.1,
    )
    n_done = len(done)  # counted here: a disabled tqdm bar never advances its ``n``
    with DatasetWriter(path) as writer, bar:
        for row, wall_time in evaluate(resolved, missing, workers=workers, scheduler=scheduler):
            writer.write(row)
            if wall_time is not None:
                wall_times.append(wall_time)
            bar.update(1)
            n_done += 1
            if progress is not None:
                progress(n_done / spec.n_samples, f"sample {row['sample_id']} {row['status']}")
    return _finish(path, spec, meta, len(missing), wall_times, time.perf_counter() - started)


def _initial_meta(
    spec: PlanSpec, path: Path, resolved: dict[str, Any], config_hash: str, campaign_hash: str
) -> dict[str, Any]:
    now = datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")
    return {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "file": path.name,
        "plan": spec.to_dict(),
        "seed": spec.seed,
        "n_samples": spec.n_samples,
        "simcore_version": __version__,
        "git_revision": git_revision(),
        "config_hash": config_hash,
        "campaign_hash": campaign_hash,
        "base_config": resolved,
        "units": UNITS,
        "created_at": now,
        "complete": False,
        "sha256": None,
    }


def _finish(
    path: Path,
    spec: PlanSpec,
    meta: dict[str, Any],
    n_evaluated: int,
    wall_times: list[float],
    elapsed: float,
) -> CampaignResult:
    dataset = read_dataset(path)
    n_rows = len(dataset.data["sample_id"])
    complete = n_rows == spec.n_samples
    sha256 = canonicalise(path) if complete else None
    n_ok = int(dataset.ok.sum())
    n_lift_off = _count_lift_off(dataset)
    meta.update(
        complete=complete,
        sha256=sha256,
        n_ok=n_ok,
        n_failed=n_rows - n_ok,
        n_lift_off=n_lift_off,
        updated_at=datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ"),
        last_run={
            "n_evaluated": n_evaluated,
            "elapsed_s": elapsed,
            "median_sample_wall_time_s": float(np.median(wall_times)) if wall_times else None,
        },
    )
    write_sidecar(path, meta)
    return CampaignResult(path, n_ok, n_rows - n_ok, n_lift_off, n_evaluated, complete, sha256,
                          elapsed)


def _count_lift_off(dataset: Dataset) -> int:
    """Successful samples flagged ``wheel_lift_off`` (0 without that column, e.g. moving force)."""
    flags = dataset.data.get("wheel_lift_off")
    if flags is None or flags.dtype.kind != "f":
        return 0
    return int(np.count_nonzero(dataset.ok & (flags == 1.0)))
