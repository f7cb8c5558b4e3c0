r"""Reliability methods on a limit state in standard normal space.

A limit state is a vectorised function ``g(u)`` of ``u`` with shape ``(n, d)``, independent
standard normal variables, returning ``(n,)``; failure is ``g(u) <= 0`` and the failure
probability is :math:`P_f = P[g(U) \le 0]`. Every method returns an :class:`Estimate`.

- :func:`crude_monte_carlo`: :math:`\hat p = k/N`, Clopper-Pearson interval.
- :func:`form`: the design point :math:`u^*` (the failure point nearest the origin) by the
  improved Hasofer-Lind-Rackwitz-Fiessler iteration (Zhang and Der Kiureghian 1995), central
  finite-difference gradients, :math:`P \approx \Phi(-\beta)`, :math:`\beta = \pm\|u^*\|`.
- :func:`sorm`: curvatures of the limit surface at :math:`u^*` from a finite-difference
  Hessian, Hohenbichler-Rackwitz: :math:`P \approx \Phi(-\beta)\prod_i (1 + \psi\kappa_i)^{-1/2}`
  with :math:`\psi = \varphi(\beta)/\Phi(-\beta)`.
- :func:`search_surface`: a directional search for the surface points nearest the origin in
  distinct directions (the failure regions a local FORM search misses);
- :func:`importance_sampling`: sampling density an equal mixture of :math:`N(u_k^*, I)` over
  the design points found, weights :math:`\varphi(u)/\frac1K\sum_k\varphi(u - u_k^*)`, run
  until a target CoV.
- :func:`subset_simulation`: Au and Beck (2001), intermediate probability ``p0 = 0.1``,
  conditional samples by a preconditioned Crank-Nicolson random walk (Cotter et al. 2013),
  CoV with the chains' correlation, summed over levels (the conservative bound).

Sampling intervals are at 95 %: Clopper-Pearson for crude Monte Carlo, a lognormal
approximation of the estimator for importance sampling and subset simulation.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, special

LimitState = Callable[[np.ndarray], np.ndarray]

#: Two-sided 95 % normal quantile.
Z95 = 1.959963984540054


@dataclass
class Estimate:
    """One method's answer for :math:`P[g \\le 0]`.

    ``cov`` and ``interval`` are ``None`` for FORM and SORM (approximations, not estimators);
    ``design_point`` and ``alpha`` (unit vector from the origin towards failure, in standard
    space) come from FORM when it ran.
    """

    method: str
    probability: float
    cov: float | None
    interval: tuple[float, float] | None
    interval_method: str | None
    n_evaluations: int
    design_point: np.ndarray | None = None
    alpha: np.ndarray | None = None
    converged: bool = True
    notes: list[str] = field(default_factory=list)

    @property
    def reliability_index(self) -> float | None:
        """:math:`\\beta = -\\Phi^{-1}(P)`, ``None`` when ``P`` is 0 or 1."""
        return reliability_index(self.probability)


def reliability_index(p: float) -> float | None:
    """:math:`-\\Phi^{-1}(p)`; ``None`` outside ``(0, 1)``."""
    if not 0.0 < p < 1.0:
        return None
    return float(-special.ndtri(p))


def failure_probability(beta: float) -> float:
    """:math:`\\Phi(-\\beta)`."""
    return float(special.ndtr(-beta))


def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Exact binomial interval of ``k`` successes in ``n``; ``(0, 1 - a^(1/n))`` for ``k = 0``."""
    alpha = 1.0 - level
    if k == 0:
        return 0.0, float(1.0 - alpha ** (1.0 / n))
    low = float(special.betaincinv(k, n - k + 1, alpha / 2))
    high = 1.0 if k == n else float(special.betaincinv(k + 1, n - k, 1 - alpha / 2))
    return low, high


def lognormal_interval(p: float, cov: float) -> tuple[float, float]:
    """95 % interval of a positive estimator with CoV ``cov``, taken as lognormal."""
    s = math.sqrt(math.log1p(cov * cov))
    return p * math.exp(-Z95 * s), min(1.0, p * math.exp(Z95 * s))


def _checked(g: LimitState, u: np.ndarray) -> np.ndarray:
    values = np.asarray(g(u), dtype=np.float64)
    if values.shape != (u.shape[0],):
        raise ValueError(f"limit state returned shape {values.shape} for {u.shape[0]} points")
    return values


def crude_monte_carlo(
    g: LimitState,
    dim: int,
    n: int,
    rng: np.random.Generator,
    target_cov: float | None = None,
    chunk: int = 262_144,
) -> Estimate:
    """:math:`k/N` over at most ``n`` standard normal points, drawn and evaluated in chunks.

    With ``target_cov`` sampling stops after the first chunk at which the CoV
    :math:`\\sqrt{(1-p)/(Np)}` is reached (with at least 10 failures).
    """
    k = done = 0
    while done < n:
        m = min(chunk, n - done)
        k += int(np.count_nonzero(_checked(g, rng.standard_normal((m, dim))) <= 0.0))
        done += m
        if target_cov is not None and k >= 10 and (done - k) / (done * k) <= target_cov**2:
            break
    p = k / done
    cov = math.sqrt((1.0 - p) / (done * p)) if k > 0 else None
    notes = [] if k else [f"no failure in {done} samples: the interval is a one-sided 95 % bound"]
    if target_cov is not None and (cov is None or cov > target_cov):
        notes.append(f"crude Monte Carlo stopped at the budget of {n} evaluations before the "
                     f"target CoV {target_cov}")
    return Estimate("crude_monte_carlo", p, cov, clopper_pearson(k, done), "clopper-pearson",
                    done, converged=cov is not None and (target_cov is None or cov <= target_cov),
                    notes=notes)


@dataclass
class _Counter:
    """A limit state that counts its evaluations."""

    g: LimitState
    n: int = 0

    def __call__(self, u: np.ndarray) -> np.ndarray:
        self.n += u.shape[0]
        return _checked(self.g, u)


def _value_and_gradient(g: _Counter, u: np.ndarray, step: float) -> tuple[float, np.ndarray]:
    """``g(u)`` and its central-difference gradient in one batch of ``2d + 1`` points."""
    d = u.size
    eye = np.eye(d) * step
    values = g(np.vstack([u[None, :], u + eye, u - eye]))
    return float(values[0]), (values[1 : d + 1] - values[d + 1 :]) / (2.0 * step)


def _hlrf(
    g: _Counter, dim: int, max_iterations: int, tol_u: float, tol_g: float, step: float
) -> tuple[np.ndarray, bool, np.ndarray | None, float]:
    """Improved HL-RF: ``(last point, converged, nearest point found on the surface, g(0))``.

    Converged when ``|g(u)| <= tol_g * max(1, |g(0)|)`` and ``u`` is parallel to the
    gradient within ``tol_u``. "On the surface" is ``|g| <= 1e-3 * max(1, |g(0)|)``.
    """
    u = np.zeros(dim)
    value, grad = _value_and_gradient(g, u, step)
    g0 = value
    scale = max(1.0, abs(value))
    surface: np.ndarray | None = None
    for _ in range(max_iterations):
        norm = float(np.linalg.norm(grad))
        if norm == 0.0 or not math.isfinite(norm):
            break
        if abs(value) <= 1e-3 * scale and (surface is None or u @ u < surface @ surface):
            surface = u.copy()
        alpha = -grad / norm
        if abs(value) <= tol_g * scale and float(np.linalg.norm(u - float(alpha @ u) * alpha)) \
                <= tol_u * max(1.0, float(np.linalg.norm(u))):
            return u, True, surface, g0
        direction = (value / norm + float(alpha @ u)) * alpha - u
        c = 2.0 * max(float(np.linalg.norm(u)) / norm, 1.0)
        merit = 0.5 * float(u @ u) + c * abs(value)
        slope = float(u @ direction) - c * abs(value)  # directional derivative bound
        lambdas = 0.5 ** np.arange(6)
        trials = u[None, :] + lambdas[:, None] * direction[None, :]
        merits = 0.5 * np.einsum("ij,ij->i", trials, trials) + c * np.abs(g(trials))
        ok = merits <= merit + 0.5 * lambdas * min(slope, 0.0)
        u = trials[int(np.argmax(ok)) if ok.any() else int(np.argmin(merits))]
        value, grad = _value_and_gradient(g, u, step)
    return u, False, surface, g0


def _slsqp(
    g: _Counter, start: np.ndarray, tol_g: float, step: float
) -> tuple[np.ndarray, bool] | None:
    """``min |u|^2 / 2`` subject to ``g(u) = 0`` by SLSQP from ``start``.

    ``(point, converged)``; a point where SLSQP stopped without converging is kept if it lies
    on the surface (``|g| <= tol_g``), else ``None``.
    """
    result = optimize.minimize(
        lambda u: 0.5 * float(u @ u), start, jac=lambda u: u, method="SLSQP",
        constraints=[{"type": "eq", "fun": lambda u: float(g(u[None, :])[0]),
                      "jac": lambda u: _value_and_gradient(g, u, step)[1]}],
        options={"maxiter": 50, "ftol": 1e-12},
    )
    if abs(float(g(result.x[None, :])[0])) > tol_g:
        return None
    return np.asarray(result.x), bool(result.success)


def form(
    g: LimitState,
    dim: int,
    max_iterations: int = 100,
    tol_u: float = 1e-4,
    tol_g: float = 1e-6,
    step: float = 1e-3,
    starts: Sequence[np.ndarray] = (),
) -> Estimate:
    """Design point :math:`u^*` and :math:`P \\approx \\Phi(-\\beta)`.

    The improved HL-RF iteration with an Armijo line search from the origin; then SLSQP
    (minimise :math:`|u|` on the surface) from each of ``starts`` (e.g. the points
    :func:`search_surface` found) and, if HL-RF did not converge (a limit surface with kinks,
    as the surrogate's clipped networks make), from the origin and the nearest surface point
    HL-RF met. The nearest point on the surface wins; ``converged`` says whether it satisfies
    the optimality conditions. ``alpha`` is :math:`u^*/\\beta`, so :math:`\\alpha_i^2` are the
    importance factors.
    """
    counter = _Counter(g)
    u, converged, surface, g0 = _hlrf(counter, dim, max_iterations, tol_u, tol_g, step)
    scale = max(1.0, abs(g0))
    found: list[tuple[np.ndarray, bool]] = [(u, True)] if converged else []
    extra = list(starts) if converged else [*starts, *(
        s for s in (surface, np.zeros(dim)) if s is not None)]
    found += [p for s in extra if (p := _slsqp(counter, s, 1e-3 * scale, step)) is not None]
    if surface is not None and not converged:
        found.append((surface, False))
    notes: list[str] = []
    if found:
        nearest, ok = min(found, key=lambda p: float(p[0] @ p[0]))
        if not converged and ok:
            notes.append("HL-RF did not converge; design point by SLSQP")
        elif converged and nearest is not u:
            notes.append("a nearer design point than HL-RF's local one was found from the "
                         "directional search")
        elif not ok:
            notes.append("FORM did not converge (a kinked or multi-modal limit surface): the "
                         "design point is the nearest surface point found, beta approximate")
        u, converged = nearest, ok
    else:
        notes.append(f"FORM did not converge (HL-RF {max_iterations} iterations, SLSQP) and "
                     "found no point on the limit surface")
    norm_u = float(np.linalg.norm(u))
    beta = norm_u if g0 > 0.0 else -norm_u
    if norm_u > 1e-12:
        alpha = u / beta
    else:
        _, grad = _value_and_gradient(counter, u, step)
        alpha = -grad / max(float(np.linalg.norm(grad)), 1e-300)
    return Estimate("form", failure_probability(beta), None, None, None, counter.n,
                    design_point=u, alpha=alpha, converged=converged, notes=notes)


def hessian(g: LimitState, u: np.ndarray, step: float = 1e-2) -> tuple[np.ndarray, int]:
    """Central finite-difference Hessian of ``g`` at ``u`` and the evaluations it took."""
    d = u.size
    eye = np.eye(d) * step
    points = [u, *(u + eye), *(u - eye)]
    pairs = [(i, j) for i in range(d) for j in range(i + 1, d)]
    for i, j in pairs:
        points += [u + eye[i] + eye[j], u + eye[i] - eye[j], u - eye[i] + eye[j],
                   u - eye[i] - eye[j]]
    values = _checked(g, np.asarray(points))
    centre, plus, minus = values[0], values[1 : d + 1], values[d + 1 : 2 * d + 1]
    h = np.diag((plus - 2.0 * centre + minus) / step**2)
    cross = values[2 * d + 1 :].reshape(-1, 4)
    for (i, j), (pp, pm, mp, mm) in zip(pairs, cross, strict=True):
        h[i, j] = h[j, i] = (pp - pm - mp + mm) / (4.0 * step**2)
    return h, len(points)


def sorm(g: LimitState, first: Estimate, step: float = 1e-2) -> Estimate:
    """Hohenbichler-Rackwitz SORM at FORM's design point ``first``.

    Curvatures :math:`\\kappa_i` are the eigenvalues of the Hessian projected on the tangent
    plane, divided by the gradient's norm (positive: the surface bends away from the origin).
    Where :math:`1 + \\psi\\kappa_i \\le 0` (a strongly concave surface) SORM does not apply
    and FORM's value is kept, with a note.
    """
    assert first.design_point is not None and first.alpha is not None
    u, alpha = first.design_point, first.alpha
    d = u.size
    beta = -float(special.ndtri(first.probability)) if 0 < first.probability < 1 else 0.0
    counter = _Counter(g)
    _, grad = _value_and_gradient(counter, u, step * 0.1)
    h, n_h = hessian(g, u, step)
    notes = list(first.notes)
    estimate = Estimate("sorm", first.probability, None, None, None,
                        first.n_evaluations + counter.n + n_h, design_point=u, alpha=alpha,
                        converged=first.converged, notes=notes)
    if d == 1 or beta <= 0.0:
        return estimate
    basis, _ = np.linalg.qr(np.column_stack([alpha, np.eye(d)]))
    tangent = basis[:, 1:d]
    curvatures = np.linalg.eigvalsh(tangent.T @ h @ tangent) / float(np.linalg.norm(grad))
    psi = float(np.exp(-0.5 * beta * beta - special.log_ndtr(-beta)) / math.sqrt(2 * math.pi))
    factors = 1.0 + psi * curvatures
    if np.any(factors <= 0.0):
        notes.append("SORM does not apply (a principal curvature makes 1 + psi*kappa <= 0); "
                     "FORM's probability is kept")
        return estimate
    estimate.probability = first.probability * float(np.prod(factors ** -0.5))
    return estimate


def search_surface(
    g: LimitState, dim: int, rng: np.random.Generator, n_directions: int = 4000,
    max_radius: float = 10.0, n_radii: int = 40, n_points: int = 4,
    min_angle_deg: float = 25.0,
) -> tuple[list[np.ndarray], int]:
    """Surface points nearest the origin in distinct directions, by a directional search.

    ``n_directions`` random unit vectors, ``g`` on ``n_radii`` radii up to ``max_radius`` along
    each, the first sign change refined by linear interpolation; the nearest point, then the
    nearest at least ``min_angle_deg`` away from those kept, up to ``n_points``. Finds the
    separate failure regions a local FORM search misses (resonance peaks of the surrogate).
    Returns the points and the evaluations spent.
    """
    directions = rng.standard_normal((n_directions, dim))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    radii = np.linspace(max_radius / n_radii, max_radius, n_radii)
    values = _checked(g, (directions[:, None, :] * radii[None, :, None]).reshape(-1, dim))
    values = values.reshape(n_directions, n_radii)
    origin = float(_checked(g, np.zeros((1, dim)))[0])
    if origin <= 0.0:
        return [np.zeros(dim)], values.size + 1
    failing = values <= 0.0
    hit = failing.any(axis=1)
    first = np.argmax(failing, axis=1)
    previous_r = np.where(first > 0, radii[np.maximum(first - 1, 0)], 0.0)
    previous_g = np.where(first > 0, values[np.arange(n_directions), np.maximum(first - 1, 0)],
                          origin)
    r_hit, g_hit = radii[first], values[np.arange(n_directions), first]
    distance = previous_r + (r_hit - previous_r) * previous_g / (previous_g - g_hit)
    distance[~hit] = np.inf
    order = [i for i in np.argsort(distance) if math.isfinite(distance[i])]
    points = distinct_directions([directions[i] * distance[i] for i in order], min_angle_deg)
    return points[:n_points], values.size + 1


def distinct_directions(points: Sequence[np.ndarray], min_angle_deg: float) -> list[np.ndarray]:
    """``points`` without those within ``min_angle_deg`` of the direction of an earlier one
    (and without the origin), order kept."""
    cos_min = math.cos(math.radians(min_angle_deg))
    kept: list[np.ndarray] = []
    units: list[np.ndarray] = []
    for p in points:
        norm = float(np.linalg.norm(p))
        if norm > 0.0 and all(float(p @ k) / norm < cos_min for k in units):
            kept.append(p)
            units.append(p / norm)
    return kept


def importance_sampling(
    g: LimitState,
    centres: np.ndarray,
    rng: np.random.Generator,
    target_cov: float,
    max_evaluations: int,
    first_batch: int = 1000,
) -> Estimate:
    """Sampling from an equal mixture of :math:`N(c_k, I)` over ``centres`` ``(K, d)`` (design
    points of the failure regions), until ``target_cov`` or the budget.

    Weights :math:`\\varphi(u) / \\frac1K\\sum_k \\varphi(u - c_k)`.
    """
    centres = np.atleast_2d(centres)
    k, d = centres.shape
    half = 0.5 * np.einsum("ij,ij->i", centres, centres)
    n = 0
    s1 = s2 = 0.0
    batch = first_batch
    cov: float | None = None
    while n < max_evaluations:
        m = min(batch, max_evaluations - n)
        u = centres[rng.integers(0, k, m)] + rng.standard_normal((m, d))
        fail = _checked(g, u) <= 0.0
        # log of the mixture-to-standard density ratio, stably: log mean_k exp(u.c_k - |c_k|^2/2)
        log_ratio = special.logsumexp(u[fail] @ centres.T - half, axis=1) - math.log(k)
        w = np.exp(-log_ratio)
        s1 += float(w.sum())
        s2 += float((w * w).sum())
        n += m
        if s1 > 0:
            p = s1 / n
            var = max(s2 / n - p * p, 0.0) / n
            cov = math.sqrt(var) / p
            if cov <= target_cov:
                break
            # samples still needed at this CoV per sample (20 % margin), at most 2^18
            need = int(1.2 * n * (cov / target_cov) ** 2) - n
            batch = int(min(max(need, batch), 262_144))
        else:
            batch = min(2 * batch, 262_144)
    p = s1 / n
    notes = []
    if cov is None:
        notes.append(f"no failure in {n} importance samples around the design points")
        return Estimate("importance_sampling", 0.0, None, None, None, n,
                        converged=False, notes=notes)
    if cov > target_cov:
        notes.append(f"importance sampling stopped at the budget of {max_evaluations} "
                     f"evaluations with CoV {cov:.3f} > target {target_cov}")
    return Estimate("importance_sampling", p, cov, lognormal_interval(p, cov), "lognormal", n,
                    converged=cov <= target_cov, notes=notes)


def _chain_correlation_factor(chain_g: np.ndarray, threshold: float) -> tuple[float, float]:
    """Fraction of chain states at or below ``threshold`` and Au-Beck's :math:`\\gamma`.

    ``chain_g`` is ``(steps, chains)``: the limit-state values of the chains of one level.
    """
    ind = (chain_g <= threshold).astype(np.float64)
    steps = ind.shape[0]
    p = float(ind.mean())
    r0 = p * (1.0 - p)
    if r0 <= 0.0 or steps < 2:
        return p, 0.0
    gamma = 0.0
    for lag in range(1, steps):
        r = float((ind[:-lag] * ind[lag:]).mean()) - p * p
        gamma += 2.0 * (1.0 - lag / steps) * r / r0
    return p, max(gamma, 0.0)


def subset_simulation(
    g: LimitState,
    dim: int,
    rng: np.random.Generator,
    n_per_level: int = 2000,
    p0: float = 0.1,
    max_levels: int = 20,
    rho: float = 0.8,
) -> Estimate:
    """Au-Beck subset simulation; stops when a level's threshold reaches 0 or at ``max_levels``.

    The CoV is Au and Beck's upper bound :math:`\\sum_j \\delta_j` (fully correlated levels),
    :math:`\\delta_j^2 = (1-p_j)/(N p_j)(1+\\gamma_j)`: on the shipped surrogate the spread over
    seeds is about that, while :math:`\\sqrt{\\sum_j \\delta_j^2}` (independent levels) is
    2-3 times too small.
    """
    n_seeds = int(round(n_per_level * p0))
    steps = n_per_level // n_seeds
    u = rng.standard_normal((n_per_level, dim))
    values = _checked(g, u)
    n_eval = n_per_level
    chain_g = values[None, :]  # level 0: independent samples, one "step" each
    probability = 1.0
    cov_sum = 0.0
    notes: list[str] = []
    for level in range(max_levels + 1):
        order = np.argsort(values, kind="stable")
        threshold = 0.5 * (values[order[n_seeds - 1]] + values[order[n_seeds]])
        reached = threshold <= 0.0
        final = reached or level == max_levels
        if final:
            threshold = 0.0
        if level == 0:
            p_level = float(np.mean(values <= threshold))
            gamma = 0.0
        else:
            p_level, gamma = _chain_correlation_factor(chain_g, threshold)
        if p_level == 0.0:
            notes.append(f"subset simulation found no failure at level {level}")
            return Estimate("subset_simulation", 0.0, None, None, None, n_eval,
                            converged=False, notes=notes)
        probability *= p_level
        cov_sum += math.sqrt((1.0 - p_level) / (p_level * n_per_level) * (1.0 + gamma))
        if final:
            if not reached:
                notes.append(f"subset simulation stopped at {max_levels} levels; the last "
                             "level's failure fraction rests on few samples")
            break
        seeds = order[:n_seeds]
        current, current_g = u[seeds].copy(), values[seeds].copy()
        states, states_g = [current.copy()], [current_g.copy()]
        scale = math.sqrt(1.0 - rho * rho)
        for _ in range(steps - 1):
            candidate = rho * current + scale * rng.standard_normal(current.shape)
            candidate_g = _checked(g, candidate)
            n_eval += n_seeds
            accept = candidate_g <= threshold
            current[accept] = candidate[accept]
            current_g[accept] = candidate_g[accept]
            states.append(current.copy())
            states_g.append(current_g.copy())
        u = np.concatenate(states)
        values = np.concatenate(states_g)
        chain_g = np.asarray(states_g)
    cov = cov_sum
    return Estimate("subset_simulation", probability, cov, lognormal_interval(probability, cov),
                    "lognormal", n_eval, converged=True, notes=notes)
