"""Reliability, sensitivity and speed limits of a bridge through its surrogate.

The input distributions come from the bridge's inspected state (preset ``bridge``) or the
paper's Table 3 (``paper_table3``), overridden per variable; every one is physically checked
(``app.reliability.marginals``). A limit state is :math:`g(u) = \\ln L - \\ln y(u)`, with one
passage :math:`\\ln y = \\mu + \\sigma z` when the irregularity scatter is included; a
prediction that is not finite is an error (422), never an exceedance.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from app.errors import InvalidInput
from app.evaluation import output_unit
from app.limits import limit_basis_for
from app.reliability import marginals, methods
from app.reliability.inputs import InputModel
from app.reliability.marginals import Marginal, make_marginal
from app.reliability.period import (
    STATE_FEATURES,
    any_exceedance_per_passage,
    period_probabilities,
)
from app.reliability.sensitivity import sobol_indices
from app.reliability.targets import target_reliability_index
from app.runtime import Runtime
from app.schemas.bridges import BridgeOut
from app.schemas.common import Range
from app.schemas.exceedance import TABLE3, Fixed, LogNormal, Normal, TruncatedNormal, Uniform
from app.schemas.passages import PASSAGE_RANGES
from app.schemas.reliability import (
    CriterionReliability,
    PeriodOut,
    ProbabilityInterval,
    ReliabilityIn,
    ReliabilityOut,
    SensitivityIn,
    SensitivityOut,
    SobolIndex,
    SpeedCurve,
    SpeedLimitsOut,
    SystemReliability,
    VariableSensitivity,
)
from app.services.bridges import limit_for
from app.surrogate import Surrogate

#: The range every sampled input is truncated to: the passage ranges, with damping at least
#: 0.1 % (no bridge has less; EN 1991-2 Table 6.6 assumes at least 0.5 % for steel and 1 % for
#: concrete, and the surrogate's response grows without bound as damping goes to 0).
SAMPLING_RANGES: dict[str, Range] = {
    **PASSAGE_RANGES,
    "damping_ratio": Range(0.001, 0.5, high_open=True),
}
#: A requested input distribution (API schema).
Dist = Normal | TruncatedNormal | Uniform | LogNormal | Fixed
#: Share of the input probability outside the validated domain that ``strict`` refuses.
STRICT_DOMAIN_MASS = 0.01
#: Largest crude Monte-Carlo run ``auto`` chooses (evaluations); beyond, importance sampling.
AUTO_CRUDE_MAX = 1_000_000
#: Speed steps of the speed-limit answer, km/h.
SPEED_STEP_KMH = 5.0
MAX_SPEED_KMH = 420.0


def preset_distributions(bridge: BridgeOut, preset: str) -> dict[str, Dist]:
    """The default distribution of every feature: the bridge's state or Table 3."""
    if preset == "paper_table3":
        return dict(TABLE3)
    return {
        **TABLE3,
        "elastic_modulus_pa": Normal(distribution="normal", mean=bridge.elastic_modulus_pa,
                                     std=bridge.elastic_modulus_std_pa),
        "damping_ratio": Normal(distribution="normal", mean=bridge.damping_ratio,
                                std=bridge.damping_ratio_std),
    }


def plain_distribution(dist: Dist) -> marginals.Dist:
    """The reliability domain's value of a requested distribution."""
    if isinstance(dist, Fixed):
        return marginals.Fixed(dist.value)
    if isinstance(dist, Uniform):
        return marginals.Uniform(dist.low, dist.high)
    if isinstance(dist, LogNormal):
        return marginals.LogNormal(dist.mean, dist.std)
    if isinstance(dist, TruncatedNormal):
        return marginals.TruncatedNormal(dist.mean, dist.std, dist.low, dist.high)
    return marginals.Normal(dist.mean, dist.std)


def build_inputs(
    model: Surrogate,
    bridge: BridgeOut,
    preset: str,
    overrides: Mapping[Any, Dist],
    scatter: bool,
) -> tuple[InputModel, dict[str, Dist]]:
    """The checked :class:`InputModel` of a query and the distributions it uses.

    Raises
    ------
    InvalidInput
        A variable the model does not take, or a physically impossible distribution.
    """
    names = [f.name for f in model.features]
    extra = sorted(set(overrides) - set(names))
    if extra:
        raise InvalidInput(f"variables: model {model.model_id} takes no {extra}; takes {names}")
    defaults = preset_distributions(bridge, preset)
    dists = {name: overrides.get(name, defaults[name]) for name in names}
    marginals: dict[str, Marginal] = {}
    fixed: dict[str, float] = {}
    for name, dist in dists.items():
        made = make_marginal(name, plain_distribution(dist), SAMPLING_RANGES[name])
        if isinstance(made, Marginal):
            marginals[name] = made
        else:
            fixed[name] = made
    return InputModel(tuple(names), marginals, fixed, scatter), dists


def domain_box(model: Surrogate) -> tuple[dict[str, float], dict[str, float]]:
    """The validated feature ranges of ``model``."""
    return ({f.name: f.min for f in model.features}, {f.name: f.max for f in model.features})


class SurrogateLimitState:
    """:math:`g(u) = \\ln L - \\ln y` of one output through the surrogate.

    ``precise`` runs the float64 graph (FORM and SORM differentiate it); otherwise the
    float32 bulk graph (:meth:`app.surrogate.Surrogate.predict_bulk`) for sampling.
    """

    def __init__(self, model: Surrogate, inputs: InputModel, column: int, limit: float,
                 precise: bool = False):
        self.model, self.inputs, self.column = model, inputs, column
        self.log_limit = math.log(limit)
        self.precise = precise

    def _fields(self, x: np.ndarray) -> dict[str, np.ndarray]:
        names = ("log_location", "log_scale") if self.inputs.scatter else ("expected",)
        if not self.precise:
            return self.model.predict_bulk(x, names)
        pred = self.model.predict(x)
        return {name: getattr(pred, name) for name in names}

    def log_response(self, u: np.ndarray) -> np.ndarray:
        """:math:`\\ln y` at standard points ``u``; refuses non-finite predictions."""
        fields = self._fields(self.inputs.feature_matrix(u))
        c = self.column
        if self.inputs.scatter:
            log_y = fields["log_location"][:, c] + fields["log_scale"][:, c] * u[:, -1]
        else:
            with np.errstate(divide="ignore"):
                log_y = np.log(fields["expected"][:, c])
        bad = ~np.isfinite(log_y)
        if bad.any():
            x = self.inputs.physical(u[int(np.argmax(bad))])
            raise InvalidInput(
                f"variables: model {self.model.model_id} gives no finite "
                f"{self.model.outputs[c]} at {x}; the input distributions reach far outside "
                "its validated domain"
            )
        return log_y

    def __call__(self, u: np.ndarray) -> np.ndarray:
        return self.log_limit - self.log_response(u)


def _subset_level_size(target_cov: float, max_evaluations: int) -> int:
    """Samples per subset level for about ``target_cov`` over a few levels, in the budget."""
    return int(min(max(2000, 60.0 / target_cov**2), max(1000, max_evaluations // 12)))


def estimate(
    precise: methods.LimitState, g: methods.LimitState, dim: int, method: str,
    target_cov: float, max_evaluations: int, rng: np.random.Generator,
) -> tuple[methods.Estimate, methods.Estimate]:
    """``(answer, form)``: the requested method's estimate and the design point.

    First a directional search (:func:`app.reliability.methods.search_surface`, on ``g``)
    for the failure regions, then FORM on the ``precise`` limit state from the origin and
    from the points found: the design point, the importance factors, and the probability
    ``auto`` chooses from. Importance sampling draws from a mixture around the design point
    and every distinct region found. Sampling methods run on ``g``.
    """
    # 2000 directions x 30 radii with the default budget, fewer with a small one
    n_directions = int(min(2000, max(50, max_evaluations // 100)))
    found, n_search = methods.search_surface(g, dim, rng, n_directions=n_directions, n_radii=30)
    first = methods.form(precise, dim, starts=found)
    first.n_evaluations += n_search
    assert first.design_point is not None
    centres = np.asarray(methods.distinct_directions([first.design_point, *found], 25.0)
                         or [first.design_point])
    if method == "form":
        return first, first
    if method == "sorm":
        return methods.sorm(precise, first), first
    budget = max(1000, max_evaluations - first.n_evaluations)
    if method == "crude_monte_carlo":
        return methods.crude_monte_carlo(g, dim, budget, rng, target_cov), first
    if method == "importance_sampling":
        return methods.importance_sampling(g, centres, rng, target_cov, budget), first
    if method == "subset_simulation":
        n_level = _subset_level_size(target_cov, budget)
        return methods.subset_simulation(g, dim, rng, n_per_level=n_level), first
    # auto
    p = first.probability
    on_surface = abs(float(precise(first.design_point[None, :])[0])) <= 1e-2
    if on_surface and p > 0.0:
        needed = (1.0 - p) / (p * target_cov**2)
        if 1.5 * needed <= min(budget, AUTO_CRUDE_MAX):
            return methods.crude_monte_carlo(g, dim, min(budget, AUTO_CRUDE_MAX), rng,
                                             target_cov), first
        answer = methods.importance_sampling(g, centres, rng, target_cov, budget)
        if answer.converged:
            answer.notes = [*first.notes, *answer.notes]
            return answer, first
        note = answer.notes
    else:
        note = first.notes
    fallback = methods.subset_simulation(
        g, dim, rng, n_per_level=_subset_level_size(target_cov, budget))
    fallback.notes = [*note, "auto: fell back to subset simulation", *fallback.notes]
    return fallback, first


def _criteria(model: Surrogate, bridge: BridgeOut, req: ReliabilityIn) -> list[tuple[str, float]]:
    """``(criterion, limit)`` pairs the request asks for."""
    if req.criterion == "all":
        pairs = [(o, limit_for(o, bridge)) for o in model.outputs]
        return [(o, lim) for o, lim in pairs if lim is not None]
    if req.criterion not in model.outputs:
        raise InvalidInput(f"criterion: {req.criterion!r} is not predicted by model "
                           f"{model.model_id}; available: {list(model.outputs)} or 'all'")
    limit = req.limit if req.limit is not None else limit_for(req.criterion, bridge)
    if limit is None:
        raise InvalidInput(f"limit: bridge has no limit for {req.criterion!r}; give one")
    return [(req.criterion, limit)]


def _period(criterion: str, probability: float, req: ReliabilityIn) -> PeriodOut:
    assert req.passages_per_year is not None
    target, cls, basis = target_reliability_index(criterion, req.years)
    beta = methods.reliability_index(probability)
    return PeriodOut(
        passages_per_year=req.passages_per_year, years=req.years,
        n_passages=req.passages_per_year * req.years, probability=probability,
        reliability_index=beta, limit_state_class=cls, target_reliability_index=target,
        target_basis=basis,
        meets_target=None if target is None
        else probability <= methods.failure_probability(target),
    )


def _prediction_fields(
    model: Surrogate, lumped: bool = False
) -> Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]:
    """``x -> (mu, sigma_a)`` of every output; ``(mu, sigma)`` with ``lumped``."""
    scale = "log_scale" if lumped else "log_scale_passage"

    def predict(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        fields = model.predict_bulk(x, ("log_location", scale))
        return fields["log_location"], fields[scale]
    return predict


def _check_domain(inputs: InputModel, model: Surrogate, strict: bool,
                  warnings: list[str]) -> float:
    low, high = domain_box(model)
    outside = inputs.mass_outside(low, high)
    if strict and outside > STRICT_DOMAIN_MASS:
        raise InvalidInput(
            f"variables: {outside:.2%} of the input probability lies outside model "
            f"{model.model_id}'s validated domain (strict allows {STRICT_DOMAIN_MASS:.0%})"
        )
    if outside > 0.0:
        warnings.append(f"{outside:.3%} of the input probability lies outside the model's "
                        "validated domain")
    return outside


def compute_reliability(rt: Runtime, req: ReliabilityIn) -> ReliabilityOut:
    """Answer a reliability query (blocking; run it in a worker thread).

    Raises
    ------
    InvalidInput
        Unknown criterion or variable, no limit, an unphysical distribution, a strict query
        off the domain, a period without the passage scatter, non-finite predictions.
    """
    start = time.perf_counter()
    cap = rt.settings.max_exceedance_samples
    if req.max_evaluations > cap:
        message = f"max_evaluations: {req.max_evaluations} above the allowed maximum {cap}"
        raise InvalidInput(message, {"max_evaluations": message})
    if req.passages_per_year is not None and not req.include_irregularity_scatter:
        raise InvalidInput("passages_per_year: the period probability needs "
                           "include_irregularity_scatter = true")
    bridge = rt.bridge(req.bridge_id)
    model = rt.models.get(req.bridge_id)
    inputs, dists = build_inputs(model, bridge, req.preset, req.variables,
                                 req.include_irregularity_scatter)
    if inputs.dim == 0:
        raise InvalidInput("variables: every input is fixed; nothing is random")
    warnings: list[str] = []
    outside = _check_domain(inputs, model, req.strict, warnings)
    criteria = _criteria(model, bridge, req)
    low, high = domain_box(model)
    periods = {}
    log_limits = {model.outputs.index(c): math.log(lim) for c, lim in criteria}
    sigma_e = {model.outputs.index(c): model.card.output(c).surrogate_log_std
               for c, _ in criteria}
    if req.passages_per_year is not None:
        periods = period_probabilities(
            _prediction_fields(model), inputs, list(log_limits), log_limits, sigma_e,
            req.passages_per_year * req.years,
        )
    rng = np.random.default_rng(req.seed)
    results = []
    for criterion, limit in criteria:
        t0 = time.perf_counter()
        col = model.outputs.index(criterion)
        answer, first = estimate(
            SurrogateLimitState(model, inputs, col, limit, precise=True),
            SurrogateLimitState(model, inputs, col, limit), inputs.dim, req.method,
            req.target_cov, req.max_evaluations, rng)
        point = inputs.physical(first.design_point) if first.design_point is not None else None
        alpha = first.alpha
        interval = None
        if answer.interval is not None and answer.interval_method is not None:
            interval = ProbabilityInterval(low=answer.interval[0], high=answer.interval[1],
                                           level=0.95, method=answer.interval_method)
        notes = list(answer.notes)
        period = None
        if col in periods and req.passages_per_year is not None:
            assert first.design_point is not None
            period = periods[col].period
            centre = {name: float(u) for name, u in zip(inputs.names, first.design_point,
                                                         strict=True) if name in STATE_FEATURES}
            if centre and math.hypot(*centre.values()) > 1.0:
                shifted = period_probabilities(
                    _prediction_fields(model), inputs, [col], log_limits, sigma_e,
                    req.passages_per_year * req.years, state_centre=centre)[col].period
                if not 0.9 * shifted <= period <= shifted / 0.9:
                    notes.append(f"period: the quadrature centred at the mean state gives "
                                 f"{period:.3e}, centred at the design point's state "
                                 f"{shifted:.3e}; the larger is reported")
                period = max(period, shifted)
        in_domain = None if point is None else inputs.in_box(point, low, high)
        if in_domain is False:
            notes.append("the design point lies outside the validated domain: the tail rests "
                         "on the surrogate's physics trend, not on simulated passages")
        results.append(CriterionReliability(
            criterion=criterion, unit=output_unit(model, criterion), limit=limit,
            limit_basis=(limit_basis_for(criterion, bridge) or "")
            if req.limit is None else "request override",
            probability=answer.probability, cov=answer.cov, confidence_interval=interval,
            reliability_index=answer.reliability_index, method=answer.method,
            n_evaluations=answer.n_evaluations + (
                first.n_evaluations if answer is not first and answer.method not in ("sorm",)
                else 0),
            design_point=point, design_point_in_domain=in_domain,
            importance_factors=None if alpha is None else {
                name: float(a * a) for name, a in zip(inputs.names, alpha, strict=True)},
            form_reliability_index=first.reliability_index if first.converged else None,
            converged=answer.converged,
            period=None if period is None else _period(criterion, period, req),
            notes=notes, elapsed_s=time.perf_counter() - t0,
        ))
    system = None
    if req.criterion == "all" and results:
        probs = [r.probability for r in results]
        any_p = any_exceedance_per_passage(_prediction_fields(model, lumped=True), inputs,
                                           list(log_limits), log_limits)
        period_probs = [r.period.probability for r in results if r.period is not None]
        system = SystemReliability(
            probability=any_p, probability_lower=max(probs),
            probability_upper=min(1.0, sum(probs)),
            reliability_index=methods.reliability_index(any_p),
            period_probability_lower=max(period_probs) if period_probs else None,
            period_probability_upper=min(1.0, sum(period_probs)) if period_probs else None,
        )
    return ReliabilityOut(
        bridge_id=req.bridge_id, model_id=model.model_id, model_version=model.version,
        preset=req.preset, distributions={k: d.model_dump() for k, d in dists.items()},
        truncated_mass={k: m.unphysical_mass for k, m in inputs.marginals.items()},
        irregularity_scatter_included=req.include_irregularity_scatter,
        out_of_domain_fraction=outside, results=results, system=system, warnings=warnings,
        seed=req.seed, n_evaluations=sum(r.n_evaluations for r in results),
        elapsed_s=time.perf_counter() - start,
    )


def compute_sensitivity(rt: Runtime, req: SensitivityIn) -> SensitivityOut:
    """Sobol indices of one passage's response (blocking).

    Raises
    ------
    InvalidInput
        As :func:`build_inputs`; a response the model lacks; fewer than one random input.
    """
    start = time.perf_counter()
    bridge = rt.bridge(req.bridge_id)
    model = rt.models.get(req.bridge_id)
    if req.response not in model.outputs:
        raise InvalidInput(f"response: {req.response!r} is not predicted by model "
                           f"{model.model_id}; available: {list(model.outputs)}")
    inputs, dists = build_inputs(model, bridge, req.preset, req.variables,
                                 req.include_irregularity_scatter)
    if inputs.dim == 0:
        raise InvalidInput("variables: every input is fixed; nothing is random")
    rows = req.n_samples * (inputs.dim + 2)
    cap = rt.settings.max_exceedance_samples
    if rows > cap:
        message = (f"n_samples: {req.n_samples} x (variables + 2) = {rows} surrogate "
                   f"evaluations, above the allowed maximum {cap}")
        raise InvalidInput(message, {"n_samples": message})
    g = SurrogateLimitState(model, inputs, model.outputs.index(req.response), 1.0)
    result = sobol_indices(lambda u: np.exp(g.log_response(u)), inputs.dim, req.n_samples,
                           np.random.default_rng(req.seed), n_bootstrap=req.n_bootstrap)
    indices = {
        name: VariableSensitivity(
            first_order=SobolIndex(estimate=float(result.first_order[i]),
                                   low=float(result.first_order_interval[i, 0]),
                                   high=float(result.first_order_interval[i, 1])),
            total=SobolIndex(estimate=float(result.total[i]),
                             low=float(result.total_interval[i, 0]),
                             high=float(result.total_interval[i, 1])),
        )
        for i, name in enumerate(inputs.names)
    }
    return SensitivityOut(
        bridge_id=req.bridge_id, response=req.response,
        unit=output_unit(model, req.response), mean=result.mean, variance=result.variance,
        indices=indices, distributions={k: d.model_dump() for k, d in dists.items()},
        n_evaluations=result.n_evaluations, seed=req.seed,
        elapsed_s=time.perf_counter() - start, model_id=model.model_id,
        model_version=model.version,
    )


def compute_speed_limits(rt: Runtime, bridge_id: str, passages_per_year: float
                         ) -> SpeedLimitsOut:
    """Highest speed step at which every criterion meets its one-year target (blocking)."""
    start = time.perf_counter()
    bridge = rt.bridge(bridge_id)
    model = rt.models.get(bridge_id)
    low, high = domain_box(model)
    if "speed_kmh" not in low:
        raise InvalidInput(f"model {model.model_id} does not take the speed")
    first = math.ceil(low["speed_kmh"] / SPEED_STEP_KMH) * SPEED_STEP_KMH
    last = min(MAX_SPEED_KMH, math.floor(high["speed_kmh"] / SPEED_STEP_KMH) * SPEED_STEP_KMH)
    speeds = np.arange(first, last + 0.5 * SPEED_STEP_KMH, SPEED_STEP_KMH)
    criteria = [(o, lim) for o in model.outputs if (lim := limit_for(o, bridge)) is not None]
    cols = [model.outputs.index(c) for c, _ in criteria]
    log_limits = {model.outputs.index(c): math.log(lim) for c, lim in criteria}
    sigma_e = {model.outputs.index(c): model.card.output(c).surrogate_log_std
               for c, _ in criteria}
    predict = _prediction_fields(model)
    betas: dict[str, list[float]] = {c: [] for c, _ in criteria}
    for v in speeds:
        inputs, _ = build_inputs(model, bridge, "bridge",
                                 {"speed_kmh": Fixed(distribution="fixed", value=float(v))},
                                 True)
        result = period_probabilities(predict, inputs, cols, log_limits, sigma_e,
                                      passages_per_year)
        for (c, _), col in zip(criteria, cols, strict=True):
            p = result[col].period
            beta = methods.reliability_index(p)
            betas[c].append(beta if beta is not None else (math.inf if p <= 0 else -math.inf))
    curves = []
    for c, lim in criteria:
        target, cls, _ = target_reliability_index(c, 1.0)
        ok = [target is not None and b >= target for b in betas[c]]
        n_ok = next((i for i, good in enumerate(ok) if not good), len(ok))
        curves.append(SpeedCurve(
            criterion=c, limit=lim, limit_state_class=cls, target_reliability_index=target,
            max_speed_kmh=float(speeds[n_ok - 1]) if n_ok else None,
            reliability_index=[None if math.isinf(b) else b for b in betas[c]],
        ))
    targeted = [cv for cv in curves if cv.target_reliability_index is not None]
    limits = [cv.max_speed_kmh if cv.max_speed_kmh is not None else -math.inf
              for cv in targeted]
    governing = targeted[int(np.argmin(limits))] if targeted else None
    all_ok = bool(targeted) and all(cv.max_speed_kmh == float(speeds[-1]) for cv in targeted)
    notes = [f"speeds from {first:g} to {last:g} km/h, the model's validated range in steps of "
             f"{SPEED_STEP_KMH:g}; speed fixed per step, E and damping from the bridge's "
             "inspected state, car-body mass Uniform(40, 48) t; a null index is a probability "
             "of 0 or 1 in double precision, and an index above 8 (P < 6e-16) is beyond what "
             "the quadrature resolves: read it as 'more than 8'; comfort criteria have no "
             "target and do not govern"]
    return SpeedLimitsOut(
        bridge_id=bridge_id, passages_per_year=passages_per_year, years=1.0,
        speeds_kmh=[float(v) for v in speeds],
        speed_limit_kmh=None if governing is None else governing.max_speed_kmh,
        governing_criterion=None if governing is None or all_ok else governing.criterion,
        limited_by_domain=all_ok and last < MAX_SPEED_KMH,
        criteria=curves, notes=notes, model_id=model.model_id, model_version=model.version,
        elapsed_s=time.perf_counter() - start,
    )
