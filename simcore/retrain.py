"""The retrain entry point the service calls: campaign -> validation campaign -> training ->
gate -> atomic export.

A retrain earns activation: the candidate is measured on a second campaign with independent
seeds, against the thresholds of :mod:`simcore.surrogate.gate` and against the active model on
the same passages. A rejected candidate raises :class:`GateRejected` and is never written.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any

from simcore.montecarlo.campaign import run_campaign
from simcore.montecarlo.plans import DEFAULT_ENVELOPE, DEFAULT_POINT, PlanSpec
from simcore.surrogate.artifact import ArtifactExistsError, write_artifact
from simcore.surrogate.card import GateThresholds
from simcore.surrogate.gate import DEFAULT_THRESHOLDS, GateRejected, check
from simcore.surrogate.training import train_surrogate

#: Plans a retrain may use.
RETRAIN_PLANS: tuple[str, ...] = ("table3", "envelope")
#: Fewest training passages of a retrain: 20 % of them calibrate the surrogate's own error.
MIN_RETRAIN_SAMPLES = 100
#: Offset of the validation campaign's seed: its passages share no seed with the training's.
VALIDATION_SEED_OFFSET = 1_000_003
#: Passage settings of every retrain campaign besides the bridge: the paper's train and track.
BASE_CONFIG: dict[str, Any] = {
    "train": {"model": "car31"},
    "irregularity": {"spectrum": "german_low", "min_wavelength_m": 1.0, "max_wavelength_m": 80.0},
}
#: Shares of the progress bar: training campaign, validation campaign; training and the gate
#: take the rest.
_CAMPAIGN_SHARE, _VALIDATION_SHARE = 0.75, 0.20


def centred_plan(plan: str, n_samples: int, seed: int, bridge: Mapping[str, Any]) -> PlanSpec:
    """The ``plan`` centred on the bridge's inspection state (its E and damping).

    Table 3 takes the bridge's E and damping as the means of its normal variables; the envelope
    scales the default envelope's E and damping bounds by the ratio of the bridge's values to
    the paper's (so 27-42 GPa becomes 21.9-34.1 GPa for an inspected 28 GPa). Values absent
    from ``bridge`` keep the paper's.
    """
    state = {name: float(bridge[name]) for name in ("elastic_modulus_pa", "damping_ratio")
             if name in bridge}
    if plan == "table3":
        return PlanSpec("table3", n_samples, seed, table3_means=state)
    envelope = dict(DEFAULT_ENVELOPE)
    for name, value in state.items():
        ratio = value / DEFAULT_POINT[name]
        envelope[name] = (envelope[name][0] * ratio, envelope[name][1] * ratio)
    return PlanSpec(plan, n_samples, seed, envelope=envelope)  # type: ignore[arg-type]


def validation_size(n_samples: int, thresholds: GateThresholds = DEFAULT_THRESHOLDS) -> int:
    """Passages of the validation campaign of a retrain on ``n_samples``."""
    return max(thresholds.min_validation_samples, n_samples // 4)


def campaign_dir(models_dir: Path, bridge_id: str, base: Mapping[str, Any]) -> Path:
    """Where a bridge's retrain datasets live: ``models_dir/bridge_id/.campaigns/<config hash>``.

    Keeping them (hidden, outside any version directory) makes a repeated or interrupted
    retrain of the same request resume its campaign instead of starting over.
    """
    digest = hashlib.sha256(json.dumps(base, sort_keys=True).encode()).hexdigest()[:16]
    return Path(models_dir) / bridge_id / ".campaigns" / digest


def retrain(
    bridge_id: str,
    bridge: dict[str, Any],
    plan: str,
    n_samples: int,
    seed: int,
    models_dir: Path,
    version: str,
    progress: Callable[[float, str], None] | None = None,
    workers: int | None = None,
    scheduler: str | None = None,
    active_model_dir: Path | None = None,
    base_config: Mapping[str, Any] | None = None,
    thresholds: GateThresholds = DEFAULT_THRESHOLDS,
) -> Path:
    """Simulate campaigns for ``bridge``, train, gate, and export a new version if it passes.

    Parameters
    ----------
    bridge_id : str
        Directory name of the bridge under ``models_dir``.
    bridge : dict
        ``bridge`` section of the passage config (JSON form): the bridge's full definition;
        its E and damping (the inspection state) centre the plan (:func:`centred_plan`).
    plan : {"table3", "envelope"}
        Sampling plan of the training campaign.
    n_samples : int
        Training passages (>= :data:`MIN_RETRAIN_SAMPLES`); the validation campaign adds
        :func:`validation_size` more.
    seed : int
        Campaign seed; also seeds the train/test split and the initial weights.
    models_dir : Path
        Root of the model registry.
    version : str
        New version name; ``models_dir/bridge_id/version`` must not exist.
    progress : callable or None
        ``progress(fraction, message)`` with fraction in [0, 1].
    workers : int or None
        Local worker processes of the campaign (None: all cores).
    scheduler : str or None
        Dask scheduler address (e.g. ``tcp://host:8786``): the campaigns run on that cluster
        instead of local processes.
    active_model_dir : Path or None
        The bridge's active model, which the candidate must not be worse than.
    base_config : mapping or None
        Passage settings besides the bridge (default :data:`BASE_CONFIG`: the paper's train
        and track).
    thresholds : GateThresholds
        The gate's thresholds.

    Returns
    -------
    Path
        The new version directory (``model.onnx`` + ``card.json``).

    Raises
    ------
    ValueError
        Unknown plan, too few samples, or an invalid bridge config.
    ArtifactExistsError
        If the version exists already (checked before any simulation).
    GateRejected
        If the candidate fails the gate; ``.result`` holds its metrics and reasons.
    """
    if plan not in RETRAIN_PLANS:
        raise ValueError(f"plan must be one of {', '.join(RETRAIN_PLANS)}, not {plan!r}")
    if n_samples < MIN_RETRAIN_SAMPLES:
        raise ValueError(f"n_samples must be >= {MIN_RETRAIN_SAMPLES}")
    models_dir = Path(models_dir)
    if (models_dir / bridge_id / version).exists():
        raise ArtifactExistsError(f"model version {models_dir / bridge_id / version} exists")
    report = progress or (lambda fraction, message: None)
    base = {**(BASE_CONFIG if base_config is None else base_config), "bridge": dict(bridge)}
    work = campaign_dir(models_dir, bridge_id, base)
    dataset = work / f"{plan}-n{n_samples}-seed{seed}.csv"
    n_validation = validation_size(n_samples, thresholds)
    validation_seed = seed + VALIDATION_SEED_OFFSET
    validation = work / f"{plan}-n{n_validation}-seed{validation_seed}.csv"
    report(0.0, f"campaign of {n_samples} passages ({plan})")
    run_campaign(
        centred_plan(plan, n_samples, seed, bridge),
        base,
        dataset,
        workers=workers,
        scheduler=scheduler,
        progress_bar=False,
        progress=lambda f, m: report(_CAMPAIGN_SHARE * f, f"campaign: {m}"),
    )
    run_campaign(
        centred_plan(plan, n_validation, validation_seed, bridge),
        base,
        validation,
        workers=workers,
        scheduler=scheduler,
        progress_bar=False,
        progress=lambda f, m: report(_CAMPAIGN_SHARE + _VALIDATION_SHARE * f, f"validation: {m}"),
    )
    report(_CAMPAIGN_SHARE + _VALIDATION_SHARE, "training the surrogate")
    trained = train_surrogate(dataset, seed=seed)
    report(0.98, "checking the candidate on the validation campaign")
    result = check(trained, validation, active_model_dir, thresholds)
    if not result.passed:
        raise GateRejected(result)
    target = write_artifact(
        trained,
        models_dir,
        bridge_id,
        version,
        description=f"retrained on {trained.dataset['n_samples']} {plan} passages, seed {seed}; "
        f"gate passed on {n_validation} validation passages",
        gate=result,
    )
    report(1.0, f"exported {target}")
    return target


__all__ = ["ArtifactExistsError", "GateRejected", "MIN_RETRAIN_SAMPLES", "centred_plan",
           "retrain", "validation_size"]
