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

The inputs are the query's distributions over the bridge's inspected state (preset
``bridge``: E and damping from the bridge record) or the paper's Table 3 (``paper_table3``),
physically checked and truncated as in ``app.reliability.marginals`` (a negative speed, a
damping ratio above 0.5, ... is refused with 422). A query where the model gives non-finite
predictions is refused too: a sample that is not finite is an error, never an exceedance.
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
from app.evaluation import output_unit
from app.reliability import methods
from app.runtime import Runtime
from app.schemas.exceedance import ExceedanceIn, ExceedanceOut, Histogram, Interval
from app.services.bridges import limit_for
from app.services.reliability import build_inputs
from app.surrogate import Surrogate

#: Chunks evaluated at once by onnxruntime (each run single-threaded): one per core, at most 4.
INFERENCE_THREADS = min(4, os.cpu_count() or 1)


def clopper_pearson(k: int, n: int, level: float = 0.95) -> Interval:
    """Exact binomial interval; one-sided upper bound when ``k == 0``."""
    low, high = methods.clopper_pearson(k, n, level)
    return Interval(low=low, high=high, level=level, method="clopper-pearson", one_sided=k == 0)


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
    Runs the float32 bulk graph.
    """
    names = ("log_scale_passage", "log_location", "log_scale") if z is not None else (
        "log_scale_passage", "expected")
    pred = model.predict_bulk(x, names)
    sigma_a = pred["log_scale_passage"][:, col]
    cov_sum = float(np.sqrt(np.expm1(sigma_a * sigma_a)).sum())
    if z is None:
        return pred["expected"][:, col].copy(), cov_sum
    y = pred["log_scale"][:, col] * z
    y += pred["log_location"][:, col]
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
    if "n_samples" not in req.model_fields_set and req.n_samples > cap:
        req = req.model_copy(update={"n_samples": cap})
    if req.n_samples > cap:
        message = f"n_samples: {req.n_samples} above the allowed maximum {cap}"
        raise InvalidInput(message, {"n_samples": message})
    bridge = rt.bridge(req.bridge_id)
    model = rt.models.get(req.bridge_id)
    if req.response not in model.outputs:
        raise InvalidInput(
            f"response: {req.response!r} is not predicted by model {model.model_id}; "
            f"available: {list(model.outputs)}"
        )
    limit = req.limit if req.limit is not None else limit_for(req.response, bridge)
    if limit is None:
        raise InvalidInput(f"limit: bridge has no limit for {req.response!r}; give one")
    inputs, dists = build_inputs(model, bridge, req.preset, req.variables, scatter=False)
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
            x = inputs.feature_matrix(rng.standard_normal((m, len(inputs.marginals))))
            off_domain = np.any((x < lo) | (x > hi), axis=1)
            z = rng.standard_normal(m) if scatter else None
            pending.append((slice(s, s + m), pool.submit(_run_chunk, model, x, col, z)))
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
        preset=req.preset,
        seed=req.seed,
        elapsed_s=time.perf_counter() - start,
        model_id=model.model_id,
        model_version=model.version,
    )
