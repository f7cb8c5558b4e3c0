"""Exceedance probability of a response by Monte Carlo through the surrogate.

Samples are drawn and evaluated in chunks of ``exceedance_chunk_rows`` rows, so
memory stays bounded; a seed reproduces the same samples for the same chunk size.

The estimate is :math:`\\hat p = k / N` with a Clopper-Pearson 95 % interval
(beta quantiles from ``scipy.special.betaincinv``, the function behind
``scipy.stats.beta.ppf``, without importing the ~45 MB of ``scipy.stats``); with
:math:`k = 0` the one-sided 95 % upper bound
:math:`1 - 0.05^{1/N} \\approx 3/N` is reported instead of "zero", and the
reliability index :math:`\\beta = -\\Phi^{-1}(p)` is then a lower bound.

With the irregularity scatter (the default) each sample is one passage drawn from the
model's predictive distribution at the sampled inputs,

.. math:: \\ln y_i = \\mu(x_i) + \\sigma(x_i) \\, z_i, \\quad z_i \\sim N(0, 1),

:math:`\\sigma = \\sqrt{\\sigma_a^2 + \\sigma_e^2}` covering the irregularity scatter and the
surrogate's own error; the :math:`z_i` of a chunk are drawn from the request's generator right
after its inputs. Without it, :math:`y_i` is the expected response over irregularity samples
(the paper's approach).

Every sampled input must be physically possible (the passage ranges of
``app.schemas.passages.PASSAGE_RANGES``); a distribution that produces anything else (a
non-positive speed, a lognormal whose samples underflow to 0, ...) is refused with 422, and so
is a query where the model gives non-finite predictions.
"""

from __future__ import annotations

import math
import os
import time
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor

import numpy as np
from scipy import special

from app.errors import InvalidInput
from app.evaluation import limit_for, output_unit
from app.runtime import Runtime
from app.schemas.common import Range
from app.schemas.exceedance import (
    TABLE3,
    ExceedanceIn,
    ExceedanceOut,
    Fixed,
    Histogram,
    Interval,
    LogNormal,
    Normal,
    TruncatedNormal,
    Uniform,
)
from app.schemas.passages import PASSAGE_RANGES
from app.surrogate import Surrogate

Dist = Normal | TruncatedNormal | Uniform | LogNormal | Fixed

#: Chunks evaluated at once by onnxruntime (each run single-threaded): one per core, at most 4.
INFERENCE_THREADS = min(4, os.cpu_count() or 1)


def lognormal_parameters(dist: LogNormal) -> tuple[float, float]:
    r"""``(mu, sigma)`` of the log of a lognormal given by its own mean and std.

    :math:`\sigma^2 = \ln(1 + (s/m)^2)`, :math:`\mu = \ln m - \sigma^2/2`, computed without
    overflow for a tiny mean.

    Raises
    ------
    InvalidInput
        If the parameters are not finite.
    """
    ratio = dist.std / dist.mean
    if ratio > 1e150:
        sigma2 = 2.0 * math.log(ratio) + math.log1p(ratio**-2)
    else:
        sigma2 = math.log1p(ratio**2)
    mu = math.log(dist.mean) - 0.5 * sigma2
    if not (math.isfinite(mu) and math.isfinite(sigma2)):
        raise InvalidInput("lognormal: mean and std give no finite log-normal parameters")
    return mu, math.sqrt(sigma2)


def sample(dist: Dist, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` float64 draws of ``dist``."""
    if isinstance(dist, Normal):
        return rng.normal(dist.mean, dist.std, n)
    if isinstance(dist, TruncatedNormal):
        a = special.ndtr((dist.low - dist.mean) / dist.std) if dist.low is not None else 0.0
        b = special.ndtr((dist.high - dist.mean) / dist.std) if dist.high is not None else 1.0
        u = rng.uniform(a, b, n)
        return np.clip(
            dist.mean + dist.std * special.ndtri(u),
            dist.low if dist.low is not None else -np.inf,
            dist.high if dist.high is not None else np.inf,
        )
    if isinstance(dist, Uniform):
        return rng.uniform(dist.low, dist.high, n)
    if isinstance(dist, LogNormal):
        mu, sigma = lognormal_parameters(dist)
        return rng.lognormal(mu, sigma, n)
    return np.full(n, dist.value)


def _check_possible(name: str, dist: Dist, values: np.ndarray, allowed: Range) -> None:
    """Refuse samples outside the physically possible range (NaN included)."""
    low = values > allowed.low if allowed.low_open else values >= allowed.low
    high = values < allowed.high if allowed.high_open else values <= allowed.high
    bad = ~(low & high)
    if bad.any():
        example = float(values[np.argmax(bad)])
        raise InvalidInput(
            f"variables.{name}: the {dist.distribution} distribution gives samples outside the "
            f"physically possible range {allowed.text()} (e.g. {example:.6g}); choose one that "
            "stays inside it"
        )


def clopper_pearson(k: int, n: int, level: float = 0.95) -> Interval:
    """Exact binomial interval; one-sided upper bound when ``k == 0``."""
    alpha = 1.0 - level
    if k == 0:
        return Interval(
            low=0.0,
            high=float(1.0 - alpha ** (1.0 / n)),
            level=level,
            method="clopper-pearson",
            one_sided=True,
        )
    low = float(special.betaincinv(k, n - k + 1, alpha / 2))
    high = 1.0 if k == n else float(special.betaincinv(k + 1, n - k, 1 - alpha / 2))
    return Interval(low=low, high=high, level=level, method="clopper-pearson", one_sided=False)


def _statement(k: int, n: int, p: float, ci: Interval, response: str, limit: float) -> str:
    if k == 0:
        return (
            f"No exceedance of {response} > {limit:.6g} in {n} samples: P < {ci.high:.2e} "
            f"(one-sided {ci.level:.0%} upper bound, about 3/N); P is not zero."
        )
    return (
        f"{k} exceedances of {response} > {limit:.6g} in {n} samples: P = {p:.3e} "
        f"({ci.level:.0%} CI {ci.low:.3e} to {ci.high:.3e})."
    )


def _run_chunk(
    model: Surrogate, x: np.ndarray, col: int, z: np.ndarray | None
) -> tuple[np.ndarray, float]:
    r"""One chunk's sampled response and the sum of its passage CoVs (runs in a helper thread).

    With ``z`` each row is one passage, :math:`e^{\mu + \sigma z}`; else the expected value.
    """
    pred = model.predict(x)
    sigma_a = pred.log_scale_passage[:, col]
    cov_sum = float(np.sqrt(np.expm1(sigma_a * sigma_a)).sum())
    if z is None:
        return pred.expected[:, col].copy(), cov_sum
    y = pred.log_scale[:, col] * z
    y += pred.log_location[:, col]
    np.exp(y, out=y)
    return y, cov_sum


def _finite(value: float) -> float | None:
    """``value`` as a float, ``None`` if it overflowed."""
    number = float(value)
    return number if math.isfinite(number) else None


def compute(rt: Runtime, req: ExceedanceIn) -> ExceedanceOut:
    """Run the Monte Carlo (blocking; call it in a worker thread).

    Raises
    ------
    InvalidInput
        Sample count above the cap, a response the model does not predict, a
        distribution for a feature the model does not take, a distribution producing
        physically impossible inputs, or non-finite predictions.
    """
    start = time.perf_counter()
    cap = rt.settings.max_exceedance_samples
    if req.n_samples > cap:
        raise InvalidInput(f"n_samples: {req.n_samples} above the allowed maximum {cap}")
    bridge = rt.bridge(req.bridge_id)
    model = rt.models.get(req.bridge_id)
    if req.response not in model.outputs:
        raise InvalidInput(
            f"response: {req.response!r} is not predicted by model {model.model_id}; "
            f"available: {list(model.outputs)}"
        )
    names = [f.name for f in model.features]
    extra = sorted(set(req.variables) - set(names))
    if extra:
        raise InvalidInput(f"variables: model {model.model_id} takes no {extra}; takes {names}")
    limit = req.limit if req.limit is not None else limit_for(req.response, bridge)
    if limit is None:
        raise InvalidInput(f"limit: bridge has no limit for {req.response!r}; give one")
    given: dict[str, Dist] = {str(k): v for k, v in req.variables.items()}
    dists = {name: given.get(name, TABLE3[name]) for name in names}
    for name, dist in dists.items():
        if isinstance(dist, LogNormal):
            try:
                lognormal_parameters(dist)
            except InvalidInput as exc:
                raise InvalidInput(f"variables.{name}.{exc.detail}") from None
    rng = np.random.default_rng(req.seed)
    col = model.outputs.index(req.response)
    scatter = req.include_irregularity_scatter
    lo = np.array([f.min for f in model.features])
    hi = np.array([f.max for f in model.features])
    y = np.empty(req.n_samples, dtype=np.float64)
    n_outside = 0
    cov_sum = 0.0
    chunk = rt.settings.exceedance_chunk_rows
    # Sampling (numpy, this thread) overlaps inference of the previous chunks (onnxruntime
    # releases the GIL) in INFERENCE_THREADS helper threads, at most that many chunks in flight.
    with ThreadPoolExecutor(max_workers=INFERENCE_THREADS,
                            thread_name_prefix="exceedance") as pool:
        pending: deque[tuple[slice, Future[tuple[np.ndarray, float]]]] = deque()
        for s in range(0, req.n_samples, chunk):
            m = min(chunk, req.n_samples - s)
            # one contiguous row per variable; the helper thread transposes it for onnxruntime
            x = np.empty((len(names), m), dtype=np.float64)
            off_domain = np.zeros(m, dtype=bool)
            for j, name in enumerate(names):
                x[j] = sample(dists[name], m, rng)
                _check_possible(name, dists[name], x[j], PASSAGE_RANGES[name])
                off_domain |= x[j] < lo[j]
                off_domain |= x[j] > hi[j]
            z = rng.standard_normal(m) if scatter else None
            pending.append((slice(s, s + m), pool.submit(_run_chunk, model, x.T, col, z)))
            n_outside += int(np.count_nonzero(off_domain))
            if len(pending) > INFERENCE_THREADS:
                rows, future = pending.popleft()
                y[rows], part = future.result()
                cov_sum += part
        while pending:
            rows, future = pending.popleft()
            y[rows], part = future.result()
            cov_sum += part
    outside = n_outside / req.n_samples
    warnings = []
    if outside > 0:
        warnings.append(f"{outside:.2%} of the samples lie outside the model's training ranges")
    finite = np.isfinite(y)
    if not finite.all():
        raise InvalidInput(
            f"variables: model {model.model_id} gives no finite {req.response} for "
            f"{int((~finite).sum())} of {req.n_samples} samples; the input distributions reach "
            "far outside its validated domain"
        )
    n = req.n_samples
    k = int(np.count_nonzero(y > limit))
    p = k / n
    ci = clopper_pearson(k, n)
    p_beta = p if k > 0 else ci.high
    beta = float(-special.ndtri(p_beta)) if 0.0 < p_beta < 1.0 else None
    qs: list[float] = np.quantile(y, req.quantiles).tolist()
    counts, edges = np.histogram(y, bins=req.n_bins)
    return ExceedanceOut(
        bridge_id=req.bridge_id,
        response=req.response,
        unit=output_unit(model, req.response),
        limit=limit,
        n_samples=n,
        n_exceedances=k,
        probability=p,
        confidence_interval=ci,
        reliability_index=beta,
        reliability_index_is_bound=k == 0,
        statement=_statement(k, n, p, ci, req.response, limit),
        mean=_finite(y.mean()),
        std=_finite(y.std()),
        max=_finite(y.max()),
        quantiles={f"{q:g}": float(v) for q, v in zip(req.quantiles, qs, strict=False)},
        histogram=Histogram(edges=edges.tolist(), counts=[int(c) for c in counts]),
        out_of_domain_fraction=outside,
        irregularity_scatter_included=scatter,
        irregularity_scatter_cov=cov_sum / n,
        surrogate_log_std=model.card.output(req.response).surrogate_log_std,
        warnings=warnings,
        distributions={name: d.model_dump() for name, d in dists.items()},
        seed=req.seed,
        elapsed_s=time.perf_counter() - start,
        model_id=model.model_id,
        model_version=model.version,
    )
