r"""Probability of at least one exceedance in ``N`` passages that share the bridge's state.

The state :math:`s` is what every passage of the period shares: the bridge's E and damping
(inspection estimates) and the surrogate's own error :math:`z_e` (epistemic, :math:`\sigma_e`
from the card). Per passage vary the speed, the car-body mass and the irregularity scatter
:math:`z_a`:

.. math:: \ln y = \mu(s, x) + \sigma_e z_e + \sigma_a(s, x) z_a .

Given :math:`s`, passages are independent, so with
:math:`p(s) = E_x[\Phi((\mu + \sigma_e z_e - \ln L)/\sigma_a)]`

.. math:: P_T = E_s[1 - (1 - p(s))^N],

not :math:`1 - (1 - \bar p)^N`. Both expectations are tensor Gauss-Hermite quadratures in
standard space (:data:`NODES` per variable; :math:`z_a` is integrated exactly by
:math:`\Phi`). With ``N = 1`` :math:`P_T` is the per-passage probability, which the tests
compare with importance sampling.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from scipy import special

from app.reliability.inputs import InputModel, standard_normal_nodes

#: Variables shared by every passage of the period (besides the surrogate error).
STATE_FEATURES = ("elastic_modulus_pa", "damping_ratio")
#: Quadrature nodes per variable (standard normal Gauss-Hermite).
#: On the shipped model at P = 7.4e-6 per passage these agree with a 1 % CoV importance
#: sampling within 0.5 % (40/12/16/8 nodes were 3 % low).
NODES: dict[str, int] = {
    "elastic_modulus_pa": 32,
    "damping_ratio": 20,
    "speed_kmh": 24,
    "carbody_mass_kg": 12,
    "surrogate_error": 8,  # 8 to 48 nodes give the same P_T to 4 digits on the shipped model
}
#: Below this score :math:`\Phi` underflows to 0 in double precision.
_UNDERFLOW_SCORE = -38.5
#: Floor of :math:`\sigma_a` (1), so that an output without scatter stays a sharp step.
_MIN_SCATTER = 1e-9

Predict = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class PeriodResult:
    """``period`` :math:`P_T` over ``n_passages`` and ``per_passage`` :math:`E_s[p(s)]`."""

    period: float
    per_passage: float
    n_passages: float


def _grid(
    names: Sequence[str], centre: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Tensor nodes ``(m, len(names))`` and weights ``(m,)`` in standard space.

    With ``centre`` :math:`c` the rule integrates :math:`E[f(U)]` as
    :math:`E[f(c + T)\\,\\varphi(c + T)/\\varphi(T)]`: the nodes move to :math:`c + t`, the
    weights take :math:`e^{-c \\cdot t - |c|^2/2}` (importance quadrature around a design point
    the centred rule does not reach).
    """
    rules = [standard_normal_nodes(NODES[name]) for name in names]
    if not rules:
        return np.zeros((1, 0)), np.ones(1)
    nodes = np.array(list(itertools.product(*(r[0] for r in rules))))
    weights = np.prod(np.array(list(itertools.product(*(r[1] for r in rules)))), axis=1)
    if centre is not None:
        weights = weights * np.exp(-nodes @ centre - 0.5 * float(centre @ centre))
        nodes = nodes + centre
    return nodes, weights


def _points(
    inputs: InputModel, state_centre: Mapping[str, float] | None = None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Standard points ``(n_s * n_x, n_random)`` of the state rule times the passage rule
    (state-major), with the state and passage weights."""
    random = inputs.random_features
    state = [n for n in random if n in STATE_FEATURES]
    passage = [n for n in random if n not in STATE_FEATURES]
    centre = None if state_centre is None else np.array([state_centre[n] for n in state])
    s_nodes, s_weights = _grid(state, centre)
    x_nodes, x_weights = _grid(passage)
    n_s, n_x = len(s_weights), len(x_weights)
    u = np.empty((n_s * n_x, len(random)))
    for j, name in enumerate(random):
        if name in state:
            u[:, j] = np.repeat(s_nodes[:, state.index(name)], n_x)
        else:
            u[:, j] = np.tile(x_nodes[:, passage.index(name)], n_s)
    return u, s_weights, x_weights


def any_exceedance_per_passage(
    predict: Predict, inputs: InputModel, columns: Sequence[int],
    log_limits: Mapping[int, float],
) -> float:
    """P that one passage exceeds at least one limit, the criteria's scatters independent
    given the inputs: :math:`E_x[1 - \\prod_i \\Phi((\\ln L_i - \\mu_i)/\\sigma_i)]`.

    ``predict(x)`` returns :math:`\\mu` and the lumped :math:`\\sigma`. The criteria share the
    irregularity sample, so their scatters are positively correlated in truth, and this
    estimate lies between the simple bounds, nearer the upper one.
    """
    u, s_weights, x_weights = _points(inputs)
    mu, sigma = predict(inputs.feature_matrix(u))
    log_safe = np.zeros(len(u))
    for col in columns:
        score = (log_limits[col] - mu[:, col]) / np.maximum(sigma[:, col], _MIN_SCATTER)
        log_safe += special.log_ndtr(score)
    weights = np.outer(s_weights, x_weights).ravel()
    return float(np.clip((-np.expm1(log_safe) * weights).sum(), 0.0, 1.0))


def period_probabilities(
    predict: Predict,
    inputs: InputModel,
    columns: Sequence[int],
    log_limits: Mapping[int, float],
    surrogate_log_std: Mapping[int, float],
    n_passages: float,
    state_centre: Mapping[str, float] | None = None,
) -> dict[int, PeriodResult]:
    """:class:`PeriodResult` of every output column in ``columns``.

    ``predict(x)`` returns :math:`\\mu` and :math:`\\sigma_a`, each ``(n, k)``.
    ``state_centre`` (standard coordinates of the state features, e.g. a design point's)
    moves the state rule there (:func:`_grid`).
    """
    u, s_weights, x_weights = _points(inputs, state_centre)
    n_s, n_x = len(s_weights), len(x_weights)
    mu, sigma_a = predict(inputs.feature_matrix(u))
    out: dict[int, PeriodResult] = {}
    for col in columns:
        m = mu[:, col].reshape(n_s, n_x)
        s = np.maximum(sigma_a[:, col], _MIN_SCATTER).reshape(n_s, n_x)
        if surrogate_log_std[col] > 0.0:
            e_nodes, e_weights = standard_normal_nodes(NODES["surrogate_error"])
        else:
            e_nodes, e_weights = np.zeros(1), np.ones(1)
        shift = surrogate_log_std[col] * e_nodes  # (n_e,)
        score = (m[:, :, None] + shift[None, None, :] - log_limits[col]) / s[:, :, None]
        live = score > _UNDERFLOW_SCORE
        hit_x = np.zeros_like(score)
        hit_x[live] = special.ndtr(score[live])
        p_state = np.clip(np.einsum("sxe,x->se", hit_x, x_weights), 0.0, 1.0)  # (n_s, n_e)
        hit = -np.expm1(n_passages * np.log1p(-np.minimum(p_state, 1.0 - 1e-16)))
        hit[p_state >= 1.0] = 1.0
        weights = s_weights[:, None] * e_weights[None, :]
        out[col] = PeriodResult(
            period=float(np.clip((hit * weights).sum(), 0.0, 1.0)),
            per_passage=float(np.clip((p_state * weights).sum(), 0.0, 1.0)),
            n_passages=n_passages,
        )
    return out
