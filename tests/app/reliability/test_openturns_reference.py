"""Our reliability methods against OpenTURNS (the field's reference library) on a limit state
in physical variables with every marginal kind the service takes.

:math:`g(x) = x_1 - x_2 x_3 x_4`, :math:`x_1` lognormal, :math:`x_2` normal, :math:`x_3`
uniform, :math:`x_4` truncated normal: non-linear, non-Gaussian, :math:`\\beta \\approx 3.4`.
OpenTURNS maps the independent marginals to standard space the same way (Rosenblatt,
:math:`u = \\Phi^{-1}(F(x))`), so FORM's design point and SORM must agree to solver tolerance and
the sampling estimates within their intervals.
"""

from __future__ import annotations

import math

import numpy as np
import openturns as ot
import pytest

from app.bounds import Bounds
from app.reliability import methods
from app.reliability.marginals import (
    LogNormal,
    Marginal,
    Normal,
    TruncatedNormal,
    Uniform,
    make_marginal,
)

ANYWHERE = Bounds(-1e12, 1e12)
DISTS = [
    LogNormal(mean=14.0, std=2.0),
    Normal(mean=3.0, std=0.6),
    Uniform(low=1.0, high=2.0),
    TruncatedNormal(mean=1.0, std=0.3, low=0.5, high=2.0),
]


def _ours() -> list[Marginal]:
    out = []
    for i, d in enumerate(DISTS):
        m = make_marginal(f"x{i + 1}", d, ANYWHERE)
        assert isinstance(m, Marginal)
        out.append(m)
    return out


def g_physical(x: np.ndarray) -> np.ndarray:
    return x[:, 0] - x[:, 1] * x[:, 2] * x[:, 3]


def g_standard(u: np.ndarray) -> np.ndarray:
    marginals = _ours()
    x = np.column_stack([m.from_standard(u[:, i]) for i, m in enumerate(marginals)])
    return g_physical(x)


@pytest.fixture(scope="module")
def reference() -> dict[str, float]:
    ot.RandomGenerator.SetSeed(0)
    sigma_log = math.sqrt(math.log1p((2.0 / 14.0) ** 2))
    marginals = [
        ot.LogNormal(math.log(14.0) - 0.5 * sigma_log**2, sigma_log, 0.0),
        ot.Normal(3.0, 0.6),
        ot.Uniform(1.0, 2.0),
        ot.TruncatedDistribution(ot.Normal(1.0, 0.3), ot.Interval(0.5, 2.0)),
    ]
    vector = ot.RandomVector(ot.JointDistribution(marginals))
    model = ot.PythonFunction(4, 1, lambda x: [x[0] - x[1] * x[2] * x[3]])
    event = ot.ThresholdEvent(ot.CompositeRandomVector(model, vector), ot.LessOrEqual(), 0.0)
    solver = ot.AbdoRackwitz()
    solver.setMaximumIterationNumber(200)
    solver.setMaximumConstraintError(1e-10)
    solver.setStartingPoint(ot.JointDistribution(marginals).getMean())
    form = ot.FORM(solver, event)
    form.run()
    result = form.getResult()
    sorm = ot.SORM(solver, event)
    sorm.run()
    u_star = np.array(result.getStandardSpaceDesignPoint())
    # importance sampling around the design point to a 0.5 % CoV: the sampling reference
    std = ot.Normal(4)
    importance = ot.Normal(ot.Point(u_star), ot.CovarianceMatrix(4))
    experiment = ot.ImportanceSamplingExperiment(importance)
    standard_event = ot.StandardEvent(event)
    algo = ot.ProbabilitySimulationAlgorithm(standard_event, experiment)
    algo.setMaximumCoefficientOfVariation(0.005)
    algo.setMaximumOuterSampling(200_000)
    algo.setBlockSize(1000)
    algo.run()
    assert std.getDimension() == 4
    sampled = algo.getResult()
    return {
        "beta": result.getHasoferReliabilityIndex(),
        "u1": u_star[0], "u2": u_star[1], "u3": u_star[2], "u4": u_star[3],
        "sorm": sorm.getResult().getEventProbabilityHohenbichler(),
        "p": sampled.getProbabilityEstimate(),
        "p_cov": sampled.getCoefficientOfVariation(),
    }


def test_form_design_point_and_sorm_equal_openturns(reference: dict[str, float]) -> None:
    first = methods.form(g_standard, 4)
    assert first.converged and first.design_point is not None
    assert first.reliability_index == pytest.approx(reference["beta"], abs=1e-4)
    expected = np.array([reference[f"u{i}"] for i in range(1, 5)])
    assert first.design_point == pytest.approx(expected, abs=1e-3)
    second = methods.sorm(g_standard, first)
    assert second.probability == pytest.approx(reference["sorm"], rel=5e-3)


def test_sampling_methods_contain_the_openturns_estimate(reference: dict[str, float]) -> None:
    assert reference["p_cov"] <= 0.006 and 1e-4 < reference["p"] < 1e-2
    rng = np.random.default_rng(0)
    first = methods.form(g_standard, 4)
    assert first.design_point is not None
    for estimate in (
        methods.importance_sampling(g_standard, first.design_point, rng, 0.03, 10**6),
        methods.subset_simulation(g_standard, 4, rng, n_per_level=10_000),
        methods.crude_monte_carlo(g_standard, 4, 10**6, rng),
    ):
        assert estimate.interval is not None
        low, high = estimate.interval
        # the reference's own 95 % half-width is about 1 %
        assert low * 0.99 <= reference["p"] <= high * 1.01, (estimate.method, low, high,
                                                            reference["p"])
