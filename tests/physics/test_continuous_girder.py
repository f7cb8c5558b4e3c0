"""Continuous girders of 2 and 3 spans vs closed forms (docs/physics.md, "Continuous girders").

Every reference is computed here with plain formulas, not with the FE code: the frequency
equation of a beam on pinned supports (slope-deflection with the dynamic stiffness functions of
a pinned-pinned span), the three-moment equation (Clapeyron) with superposition for static
point loads, and a modal superposition of the two lowest closed-form modes for a resonant series
of moving forces.
"""

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq
from scipy.signal import cont2discrete, lfilter, ss2tf

from simcore.bridge import BridgeModel
from simcore.config import BridgeConfig, validate_config
from simcore.coupling.moving_force import solve_moving_force

L = 23.1  #: span of the paper's girder [m]


def bending(cfg: BridgeConfig) -> tuple[float, float]:
    """(EI vertical [N m^2], m [kg/m]) of a bridge config."""
    return cfg.elastic_modulus_pa * cfg.inertia_vertical_m4, cfg.mass_per_length_kg_m


# ---------------------------------------------------------------------------- frequencies
def frequency_determinant(lam: np.ndarray, ratios: tuple[float, ...]) -> np.ndarray:
    r"""Determinant of the support-rotation dynamic stiffness of spans ``ratios * L``.

    A span of length :math:`\ell` with :math:`w = 0` at both ends vibrating at
    :math:`\lambda = \ell (m \omega^2 / EI)^{1/4}` has end moments
    :math:`M = (EI/\ell)(s \theta_1 + c \theta_2)` with
    :math:`s = \lambda (\sin\lambda \cosh\lambda - \cos\lambda \sinh\lambda) / D`,
    :math:`c = \lambda (\sinh\lambda - \sin\lambda) / D`,
    :math:`D = 1 - \cos\lambda \cosh\lambda` (Kolousek; static limit s = 4, c = 2). Zero moment
    at every support (pinned ends, continuous over the piers) gives the frequency equation
    :math:`\det K = 0`. ``lam`` holds values of :math:`\lambda` of a span of length L.
    """
    lam = np.atleast_1d(np.asarray(lam, dtype=float))
    k = np.zeros((lam.size, len(ratios) + 1, len(ratios) + 1))
    for i, r in enumerate(ratios):
        x = lam * r
        d = 1.0 - np.cos(x) * np.cosh(x)
        s = x * (np.sin(x) * np.cosh(x) - np.cos(x) * np.sinh(x)) / d / r
        c = x * (np.sinh(x) - np.sin(x)) / d / r
        k[:, i, i] += s
        k[:, i + 1, i + 1] += s
        k[:, i, i + 1] += c
        k[:, i + 1, i] += c
    return np.linalg.det(k)


def frequency_parameters(ratios: tuple[float, ...], n_roots: int) -> np.ndarray:
    """The lowest ``n_roots`` roots lambda (of a span of length L) of the frequency equation.

    Sign changes across a pole (a zero of some D, a clamped-clamped span) are skipped.
    """
    grid = np.linspace(0.5, 9.0, 8501)
    det = frequency_determinant(grid, ratios)
    pole = np.prod([1.0 - np.cos(grid * r) * np.cosh(grid * r) for r in ratios], axis=0)
    change = np.flatnonzero((det[:-1] * det[1:] < 0) & (pole[:-1] * pole[1:] > 0))
    roots = [brentq(lambda x: frequency_determinant(x, ratios)[0], grid[j], grid[j + 1],
                    xtol=1e-13) for j in change[:n_roots]]
    assert len(roots) == n_roots
    return np.array(roots)


#: lambda L of equal spans on pinned supports as tabulated (e.g. Blevins, Formulas for Natural
#: Frequency and Mode Shape, 1979, continuous beams on equally spaced pinned supports):
#: 2 spans pi, 3.9266 (tan = tanh, a pinned-clamped span), 2 pi, 7.0686; 3 spans pi, 3.5564,
#: 4.2975, 2 pi, 6.7076, 7.4295.
TABULATED = {2: (np.pi, 3.9266, 2 * np.pi, 7.0686),
             3: (np.pi, 3.5564, 4.2975, 2 * np.pi, 6.7076, 7.4295)}


@pytest.mark.parametrize("n_spans", [2, 3])
def test_frequency_equation_reproduces_the_tabulated_values(n_spans):
    lam = frequency_parameters((1.0,) * n_spans, 2 * n_spans)
    np.testing.assert_allclose(lam, TABULATED[n_spans], atol=1e-4,
                               err_msg="roots of the frequency equation vs tabulated lambda L")


@pytest.mark.parametrize("spans", [(L, L), (L, L, L), (20.0, 28.0), (18.0, 25.0, 21.0)])
def test_vertical_frequencies_of_continuous_girders(spans):
    """FE vertical bending frequencies vs the frequency equation, within 0.1 %.

    The first one of equal spans is the simply supported span's (lambda L = pi); 20 elements
    per span put the FE within 1.5e-5 of the closed form for these modes.
    """
    cfg = BridgeConfig(spans_m=spans)
    ei, m = bending(cfg)
    n = 2 * len(spans)
    lam = frequency_parameters(tuple(s / spans[0] for s in spans), n)
    expected = lam**2 / (2 * np.pi * spans[0] ** 2) * np.sqrt(ei / m)
    fe = BridgeModel(cfg).all_modes.by_kind()["vertical"][:n]
    np.testing.assert_allclose(fe, expected, rtol=1e-3, err_msg=f"spans {spans}")
    if len(set(spans)) == 1:
        simply_supported = np.pi / (2 * spans[0] ** 2) * np.sqrt(ei / m)
        assert fe[0] == pytest.approx(simply_supported, rel=1e-3)


# ---------------------------------------------------------------------------- statics
def three_moment_deflection(spans: tuple[float, ...], load_x: float, p: float, ei: float,
                            x: np.ndarray) -> np.ndarray:
    r"""Deflection (downward) at ``x`` of a continuous beam under a point load ``p`` at ``load_x``.

    Support moments (sagging positive) from the three-moment equation at every pier j,
    :math:`M_{j-1} L_j + 2 M_j (L_j + L_{j+1}) + M_{j+1} L_{j+1} =
    -P a b (L + a)/L` (load in the span left of the pier) or :math:`-P a b (L + b)/L` (right
    of it), a, b the load's distances to the loaded span's left and right support; then every
    span is simply supported under its end moments (:math:`EI w'' = -M`) plus the load.
    """
    n = len(spans)
    edges = np.concatenate([[0.0], np.cumsum(spans)])
    i = min(int(np.searchsorted(edges, load_x, side="right")) - 1, n - 1)
    span, a = spans[i], load_x - edges[i]
    b = span - a
    moments = np.zeros(n + 1)
    if n > 1:
        lhs = np.zeros((n - 1, n - 1))
        rhs = np.zeros(n - 1)
        for j in range(n - 1):  # pier j + 1, between span j and span j + 1
            lhs[j, j] = 2.0 * (spans[j] + spans[j + 1])
            if j > 0:
                lhs[j, j - 1] = spans[j]
            if j < n - 2:
                lhs[j, j + 1] = spans[j + 1]
        if i <= n - 2:
            rhs[i] -= p * a * b * (span + a) / span
        if i >= 1:
            rhs[i - 1] -= p * a * b * (span + b) / span
        moments[1:-1] = np.linalg.solve(lhs, rhs)
    out = np.zeros_like(x)
    for k, xk in enumerate(x):
        s = min(int(np.searchsorted(edges, xk, side="right")) - 1, n - 1)
        ls, xi = spans[s], (xk - edges[s]) / spans[s]
        w = ls**2 / (6 * ei) * (moments[s] * (2 * xi - 3 * xi**2 + xi**3)
                                + moments[s + 1] * (xi - xi**3))
        if s == i:
            u = xk - edges[s]
            w += (p * b * u * (ls**2 - b**2 - u**2) / (6 * ei * ls) if u <= a else
                  p * a * (ls - u) * (ls**2 - a**2 - (ls - u) ** 2) / (6 * ei * ls))
        out[k] = w
    return out


def test_three_moment_reference_gives_the_textbook_two_span_value():
    # two equal spans, load at the middle of one: 23 P L^3 / (1536 EI) under the load
    w = three_moment_deflection((L, L), L / 2, 1.0, 1.0, np.array([L / 2]))
    assert w[0] == pytest.approx(23 * L**3 / 1536, rel=1e-12)


@pytest.mark.parametrize("spans", [(L, L), (L, L, L), (20.0, 28.0), (18.0, 25.0, 21.0)])
@pytest.mark.parametrize("load_fraction", [0.13, 0.37, 0.5, 0.81])
def test_static_deflection_under_a_point_load(spans, load_fraction):
    """FE static deflection at every mid-span, under the load and at the quarter points vs
    the three-moment closed form, within 0.1 % of the largest deflection.

    Loads between nodes (0.13, 0.37, 0.81 of the length) and at a node (0.5); a cubic
    Hermite element is exact at the nodes, so the error is that of the loaded element only
    (1.1e-4 of the largest deflection measured).
    """
    cfg = BridgeConfig(spans_m=spans)
    ei, _ = bending(cfg)
    bridge = BridgeModel(cfg)
    total = sum(spans)
    load_x, p = load_fraction * total, 1.0e5
    x = np.array([*(o.x_m for o in bridge.observation_points), load_x,
                  0.25 * total, 0.75 * total])
    u = bridge.static_deflection(p * bridge.point_shapes(np.array([load_x])).w[0])
    fe = bridge.point_shapes(x).w @ u
    expected = three_moment_deflection(spans, load_x, p, ei, x)
    scale = np.max(np.abs(expected))
    np.testing.assert_allclose(fe, expected, atol=1e-3 * scale,
                               err_msg=f"spans {spans}, load at {load_x:.2f} m")


# ---------------------------------------------------------------------------- moving forces
def clamped_pinned_parameter() -> float:
    """lambda of a pinned-clamped span, root of tan = tanh near 3.93 (symmetric 2-span mode)."""
    return brentq(lambda x: np.tan(x) - np.tanh(x), 3.5, 4.2, xtol=1e-14)


def two_span_modes(span: float) -> tuple[tuple[float, float], list]:
    r"""(lambda_1, lambda_2) and shapes of the two lowest modes of 2 equal pinned spans.

    Mode 1 is antisymmetric, :math:`\sin(\pi x / L)` over both spans; mode 2 symmetric, each
    span pinned at its abutment and clamped over the pier:
    :math:`\sin(\lambda\xi) - (\sin\lambda / \sinh\lambda)\sinh(\lambda\xi)`, mirrored.
    """
    lam2 = clamped_pinned_parameter()

    def phi1(x: np.ndarray) -> np.ndarray:
        return np.sin(np.pi * x / span)

    def phi2(x: np.ndarray) -> np.ndarray:
        xi = np.minimum(x, 2 * span - x) / span
        return np.sin(lam2 * xi) - np.sin(lam2) / np.sinh(lam2) * np.sinh(lam2 * xi)

    return (np.pi, lam2), [phi1, phi2]


def test_resonant_moving_forces_on_two_spans_match_modal_superposition():
    """A series of equal axle loads at the resonant speed (spacing x first frequency) over
    two equal spans: FE (2-mode basis, Newmark) vs the two closed-form modes integrated
    exactly (state space with a first-order hold), within 0.1 % of the peak at both mid-spans.

    Modal damping from the model's definition (Rayleigh, ``damping_ratio`` at the first
    vertical and first lateral mode), computed from the closed-form frequencies.
    """
    spacing, n_axles, p = 12.0, 8, 1.0e5
    cfg0 = BridgeConfig(spans_m=(L, L), track_eccentricity_m=0.0)
    ei, m = bending(cfg0)
    lams, shapes = two_span_modes(L)
    omegas = np.array([(lam / L) ** 2 * np.sqrt(ei / m) for lam in lams])
    speed = omegas[0] / (2 * np.pi) * spacing
    config = validate_config({
        "bridge": cfg0.model_dump(),
        "train": {"model": "moving_force", "axle_positions_m": list(spacing * np.arange(n_axles)),
                  "axle_loads_n": [p] * n_axles},
        "speed_kmh": 3.6 * speed,
        "solver": {"n_modes": 2, "dt_s": 2e-4},
    })
    result = solve_moving_force(config)
    assert result.observations is not None
    fe = result.observations.displacement_m  # (n_steps, 2)
    assert BridgeModel(config.bridge).modes(2).kinds == ("vertical", "vertical")

    lateral = (np.pi / L) ** 2 * np.sqrt(cfg0.elastic_modulus_pa * cfg0.inertia_lateral_m4 / m)
    zeta = cfg0.damping_ratio
    a0 = 2 * zeta * omegas[0] * lateral / (omegas[0] + lateral)
    a1 = 2 * zeta / (omegas[0] + lateral)
    zetas = a0 / (2 * omegas) + a1 * omegas / 2
    masses = np.array([m * quad(lambda x, f=f: f(x) ** 2, 0.0, 2 * L, limit=200)[0]
                       for f in shapes])

    def modal_history(axles: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Modal coordinates and rates ``(4, n_steps)`` of axle loads ``p`` at ``axles``,
        exact for the modal forces interpolated linearly on a grid 10 times finer than ``t``
        (state space discretised with a first-order hold, run by ``lfilter``)."""
        fine = np.linspace(0.0, t[-1], 10 * (t.size - 1) + 1)
        x = speed * fine[:, None] - axles[None, :]
        on = (x >= 0.0) & (x <= 2 * L)
        out = []
        for f, w, z, mass in zip(shapes, omegas, zetas, masses, strict=True):
            force = p * np.where(on, f(np.clip(x, 0.0, 2 * L)), 0.0).sum(axis=1) / mass
            system = (np.array([[0.0, 1.0], [-(w**2), -2 * z * w]]), np.array([[0.0], [1.0]]),
                      np.eye(2), np.zeros((2, 1)))
            num, den = ss2tf(*cont2discrete(system, fine[1], method="foh")[:4])
            out.append([lfilter(num[i], den, force)[::10] for i in range(2)])  # q, q'
        return np.array([out[0][0], out[1][0], out[0][1], out[1][1]])

    t = result.time_s
    train = modal_history(spacing * np.arange(n_axles), t)
    points = np.array([L / 2, 1.5 * L])
    reference = train[:2].T @ np.array([f(points) for f in shapes])  # (n_steps, 2)
    for k in range(2):
        peak = np.max(np.abs(reference[:, k]))
        error = np.max(np.abs(fe[:, k] - reference[:, k])) / peak  # 1.1e-4 measured
        assert error <= 1e-3, f"mid-span {k + 1}: {error:.2e} of the peak"
    # resonance: the axles leave one period T = 1 / f1 apart, so the first mode's free
    # vibrations after the train add in phase: sum_k exp(zeta w1 k T) (k = 0..7, 12.94) times
    # that of the first axle alone (damped from its exit to the end)
    single = modal_history(np.zeros(1), t)

    def amplitude(y: np.ndarray) -> float:
        return float(np.hypot(y[0, -1], y[2, -1] / omegas[0]))

    in_phase = np.sum(np.exp(zetas[0] * omegas[0] * np.arange(n_axles) * spacing / speed))
    assert amplitude(train) / amplitude(single) == pytest.approx(in_phase, rel=1e-3), (
        "resonant build-up")
