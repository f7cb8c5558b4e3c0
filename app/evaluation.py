"""Pure evaluation of passages: features from a request, predictive distributions, verdict.

For given inputs the response :math:`y` of one passage is lognormal,
:math:`\\ln y \\sim N(\\mu, \\sigma^2)` (``log_location``, ``log_scale`` of the graph;
:math:`\\sigma = \\sqrt{\\sigma_a^2 + \\sigma_e^2}` includes the surrogate's own error). Each
response reports

.. math::

    \\text{value} = \\text{expected output of the graph}, \\qquad
    \\text{std} = e^{\\mu + \\sigma^2/2} \\sqrt{e^{\\sigma^2} - 1},

    \\text{interval\\_90} = [e^{\\mu - z_{0.95} \\sigma}, e^{\\mu + z_{0.95} \\sigma}], \\qquad
    y_k = e^{\\mu + \\Phi^{-1}(q) \\sigma},

    \\text{scatter\\_cov} = \\sqrt{e^{\\sigma_a^2} - 1},

and the verdict is decided on :math:`y_k / \\text{limit}` of every criterion. Inputs outside
the card's feature ranges (the validated domain) give the verdict ``unknown``, never ``pass``.

The evaluation works on plain values (:class:`BridgeCriteria`, :class:`PassageInputs`,
:class:`Response`); the passage service converts from and to the API schemas.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from scipy import special

from app.errors import InvalidInput, OutOfDomain
from app.monitoring.residuals import SensorNoise, standardised_residual
from app.surrogate import Prediction, Surrogate
from app.vocab import Verdict

#: Normal quantile of the two-sided 90 % interval of one passage.
Z_95 = float(special.ndtri(0.95))


@dataclass(frozen=True)
class BridgeCriteria:
    """What evaluating a passage needs of its bridge."""

    #: Inspected E, Pa, and damping ratio, 1: the features' values when a request omits them.
    elastic_modulus_pa: float
    damping_ratio: float
    #: Code limit per output name, in the output's unit (``None``: no limit applies).
    limits: Mapping[str, float | None]
    #: Basis of each output's limit (code clause or admin text), ``None`` without a limit.
    limit_bases: Mapping[str, str | None]
    #: Sensor noise per output name.
    sensor_noise: Mapping[str, SensorNoise]


@dataclass(frozen=True)
class PassageInputs:
    """What evaluating a passage reads of its request."""

    #: Inputs sent, by feature name (SI units); ``None``: not sent, a default applies.
    given: Mapping[str, float | None]
    #: Measured responses sent, by output name (output units).
    measured: Mapping[str, float]
    #: Refuse inputs outside the validated domain instead of answering ``unknown``.
    strict: bool


class Response(NamedTuple):
    """One predicted response (fields of ``app.schemas.passages.ResponseValue``, output
    units)."""

    name: str
    unit: str
    value: float
    std: float
    interval_90: tuple[float, float]
    characteristic_value: float
    skill: float
    scatter_cov: float
    surrogate_log_std: float
    limit: float | None
    limit_basis: str | None
    utilisation: float | None
    expected_utilisation: float | None
    measured: float | None
    residual: float | None
    z: float | None


def output_unit(model: Surrogate, output: str) -> str:
    """Unit of ``output`` from the card."""
    return model.card.output(output).unit


@dataclass(frozen=True)
class Evaluation:
    """Result of one passage before it gets an id and is stored."""

    inputs: dict[str, float]
    responses: list[Response]
    characteristic_quantile: float
    governing_criterion: str | None
    max_utilisation: float | None
    verdict: Verdict
    verdict_reason: str
    in_domain: bool
    warnings: list[str]
    anomalies: list[str]
    monitored: bool


def feature_row(req: PassageInputs, bridge: BridgeCriteria, model: Surrogate
                ) -> dict[str, float]:
    """Surrogate inputs of ``req`` in card order; defaults from the bridge and the card."""
    values: dict[str, float] = {}
    for feat in model.features:
        given = req.given[feat.name]
        if given is None and feat.name == "elastic_modulus_pa":
            given = bridge.elastic_modulus_pa
        elif given is None and feat.name == "damping_ratio":
            given = bridge.damping_ratio
        elif given is None and feat.name == "carbody_mass_kg":
            given = 0.5 * (feat.min + feat.max)
        values[feat.name] = float(given)  # type: ignore[arg-type]  # speed_kmh: required
    return values


def domain_warnings(values: dict[str, float], model: Surrogate) -> list[str]:
    """One message per input outside the card's validated range."""
    return [
        f"{f.name}={values[f.name]:.6g} outside the model's training range "
        f"[{f.min:.6g}, {f.max:.6g}] {f.unit}".rstrip()
        for f in model.features
        if not f.min <= values[f.name] <= f.max
    ]


@dataclass(frozen=True)
class PassageDistribution:
    """Summary of one passage's lognormal response (output units)."""

    value: float
    std: float
    interval_90: tuple[float, float]
    characteristic_value: float
    scatter_cov: float


def passage_distribution(
    expected: float, mu: float, sigma_a: float, sigma: float, quantile: float
) -> PassageDistribution:
    """Moments and quantiles of :math:`\\ln y \\sim N(\\mu, \\sigma^2)` (module docstring).

    Parameters
    ----------
    expected
        The graph's expected value over irregularity samples.
    mu, sigma
        Log location and log scale of one passage, surrogate error included.
    sigma_a
        Log scale of the irregularity scatter alone.
    quantile
        Characteristic quantile q in (0.5, 1).
    """
    mean_sigma = math.exp(mu + 0.5 * sigma**2)
    return PassageDistribution(
        value=expected,
        std=mean_sigma * math.sqrt(math.expm1(sigma**2)),
        interval_90=(math.exp(mu - Z_95 * sigma), math.exp(mu + Z_95 * sigma)),
        characteristic_value=math.exp(mu + _normal_quantile(quantile) * sigma),
        scatter_cov=math.sqrt(math.expm1(sigma_a**2)),
    )


@functools.cache
def _normal_quantile(q: float) -> float:
    """:math:`\\Phi^{-1}(q)`, once per quantile (the setting is fixed while serving)."""
    return float(special.ndtri(q))


def _verdict(
    governing: Response | None, warnings: list[str], warning_level: float
) -> tuple[Verdict, str]:
    if warnings:
        return "unknown", (
            "inputs outside the model's validated domain (" + "; ".join(warnings)
            + "): the prediction is an extrapolation, so no verdict"
        )
    if governing is None or governing.utilisation is None:
        return "unknown", "no predicted response has a limit"
    util = governing.utilisation
    text = (
        f"{governing.name}: characteristic value {governing.characteristic_value:.4g} "
        f"{governing.unit} is {util:.3f} of the limit {governing.limit:.4g}"
    )
    if util >= 1.0:
        return "fail", text + " (>= 1)"
    if util >= warning_level:
        return "warning", text + f" (>= {warning_level:g})"
    return "pass", text + f" (< {warning_level:g})"


def _row_values(pred: Prediction, i: int) -> list[tuple[float, float, float, float]]:
    return list(zip(pred.expected[i].tolist(), pred.log_location[i].tolist(),
                    pred.log_scale_passage[i].tolist(), pred.log_scale[i].tolist(), strict=True))


def evaluate(
    reqs: Sequence[PassageInputs],
    bridges: Sequence[BridgeCriteria],
    models: Sequence[Surrogate],
    warning_level: float,
    quantile: float,
    anomaly_z: float,
) -> list[Evaluation]:
    """Evaluate passages; rows sharing a model run in one ONNX call.

    Parameters
    ----------
    reqs, bridges, models
        One request, its bridge and its bridge's active model per passage.
    warning_level
        Utilisation from which the verdict is ``warning``.
    quantile
        Characteristic quantile q of one passage's response (setting
        ``CHARACTERISTIC_QUANTILE``).
    anomaly_z
        A measured response with ``|z|`` above it is an anomaly (setting ``ANOMALY_Z``).

    Raises
    ------
    OutOfDomain
        A request with ``strict=true`` has an input outside the validated range.
    InvalidInput
        The model gives no finite prediction at a request's inputs (far outside its domain),
        or a measured response is not one of the model's outputs.
    """
    for i, (req, model) in enumerate(zip(reqs, models, strict=True)):
        unknown = sorted(set(req.measured) - set(model.outputs))
        if unknown:
            where = f"passages[{i}]." if len(reqs) > 1 else ""
            raise InvalidInput(f"{where}measured.{unknown[0]}: model {model.model_id} does not "
                               f"predict it; it predicts {', '.join(model.outputs)}")
    rows = [feature_row(r, b, m) for r, b, m in zip(reqs, bridges, models, strict=True)]
    warnings = [domain_warnings(v, m) for v, m in zip(rows, models, strict=True)]
    for i, (req, warn) in enumerate(zip(reqs, warnings, strict=True)):
        if req.strict and warn:
            where = f"passages[{i}]: " if len(reqs) > 1 else ""
            raise OutOfDomain(where + "; ".join(warn))
    preds: list[list[tuple[float, float, float, float]]] = [[] for _ in reqs]
    for model in {id(m): m for m in models}.values():
        idx = [i for i, m in enumerate(models) if m is model]
        x = np.array([list(rows[i].values()) for i in idx], dtype=np.float64)
        out = model.predict(x)
        for k, i in enumerate(idx):
            preds[i] = _row_values(out, k)
    return [
        _one(i, len(reqs), reqs[i], rows[i], preds[i], bridges[i], models[i], warnings[i],
             warning_level, quantile, anomaly_z)
        for i in range(len(reqs))
    ]


def _one(
    index: int,
    count: int,
    req: PassageInputs,
    inputs: dict[str, float],
    pred: list[tuple[float, float, float, float]],
    bridge: BridgeCriteria,
    model: Surrogate,
    warnings: list[str],
    warning_level: float,
    quantile: float,
    anomaly_z: float,
) -> Evaluation:
    measured = req.measured
    responses = []
    for spec, (expected, mu, sigma_a, sigma) in zip(model.card.outputs, pred, strict=True):
        try:
            dist = passage_distribution(expected, mu, sigma_a, sigma, quantile)
        except (OverflowError, ValueError):
            dist = None
        limit = bridge.limits.get(spec.name)
        numbers = () if dist is None else (
            dist.value, dist.std, *dist.interval_90, dist.characteristic_value,
            dist.scatter_cov, dist.characteristic_value / limit if limit else 0.0,
        )
        if dist is None or not all(math.isfinite(v) and v >= 0 for v in numbers):
            where = f"passages[{index}]: " if count > 1 else ""
            raise InvalidInput(
                f"{where}model {model.model_id} gives no finite prediction of {spec.name} at "
                f"{inputs}; these inputs lie far outside its validated domain"
            )
        got, residual, z = _measured_fields(measured.get(spec.name), dist.value, mu, sigma,
                                            bridge.sensor_noise[spec.name])
        responses.append(
            Response(
                name=spec.name,
                unit=spec.unit,
                value=dist.value,
                std=dist.std,
                interval_90=dist.interval_90,
                characteristic_value=dist.characteristic_value,
                skill=spec.metrics.skill,
                scatter_cov=dist.scatter_cov,
                surrogate_log_std=spec.surrogate_log_std,
                limit=limit,
                limit_basis=bridge.limit_bases.get(spec.name),
                utilisation=dist.characteristic_value / limit if limit else None,
                expected_utilisation=dist.value / limit if limit else None,
                measured=got,
                residual=residual,
                z=z,
            )
        )
    rated = [r for r in responses if r.utilisation is not None]
    governing = max(rated, key=lambda r: r.utilisation or 0.0) if rated else None
    verdict, reason = _verdict(governing, warnings, warning_level)
    return Evaluation(
        inputs=inputs,
        responses=responses,
        characteristic_quantile=quantile,
        governing_criterion=governing.name if governing else None,
        max_utilisation=governing.utilisation if governing else None,
        verdict=verdict,
        verdict_reason=reason,
        in_domain=not warnings,
        warnings=warnings,
        anomalies=[r.name for r in responses if r.z is not None and abs(r.z) > anomaly_z],
        monitored=bool(measured) and not warnings and req.given.get("elastic_modulus_pa") is None
        and req.given.get("damping_ratio") is None,
    )


def _measured_fields(
    measured: float | None, expected: float, mu: float, sigma: float, noise: SensorNoise
) -> tuple[float | None, float | None, float | None]:
    """``(measured, residual, z)`` of one response (all ``None`` if not measured)."""
    if measured is None:
        return None, None, None
    return measured, measured - expected, standardised_residual(measured, mu, sigma, noise)
