"""CUSUM drift test: run lengths against Siegmund's approximation, clipping, restarts."""

from __future__ import annotations

import numpy as np
import pytest

from app.monitoring.cusum import CusumParams, CusumState, siegmund_run_length, step


def _run_lengths(shift: float, params: CusumParams, n_runs: int, seed: int) -> np.ndarray:
    """Passages until the upper side alarms, z ~ N(shift, 1), by direct simulation."""
    rng = np.random.default_rng(seed)
    out = np.empty(n_runs)
    for r in range(n_runs):
        state, n = CusumState(), 0
        while True:
            n += 1
            state, crossed = step(state, float(rng.standard_normal() + shift), params)
            if any(d == "upper" for d, _ in crossed):
                break
        out[r] = n
    return out


@pytest.mark.parametrize(("shift", "runs"), [(0.0, 300), (1.5, 2000)])
def test_average_run_length_agrees_with_siegmunds_approximation(shift: float, runs: int) -> None:
    # small h keeps the in-control runs short (ARL ~ 150); clip far out of reach
    params = CusumParams(reference=0.5, threshold=3.0, clip=50.0)
    simulated = _run_lengths(shift, params, runs, seed=11).mean()
    # Siegmund's formula is accurate to a few % for these h (Montgomery, SQC, table 9.3);
    # 3 standard errors of the simulated mean (run lengths are ~geometric) plus 5 %
    tolerance = 3 * simulated / np.sqrt(runs) + 0.05 * simulated
    assert abs(simulated - siegmund_run_length(shift, params)) < tolerance


def test_the_default_test_is_quiet_in_control_and_quick_on_a_two_sigma_shift() -> None:
    params = CusumParams()
    assert siegmund_run_length(0.0, params) > 2000 * 100  # per side, vs one per 2000 allowed
    assert siegmund_run_length(2.0, params) < 10


def test_faulty_readings_count_at_most_the_clip_each() -> None:
    params = CusumParams()  # k = 1, h = 6, c = 4: each reading adds at most 3
    state = CusumState()
    for n in (1, 2):
        state, crossed = step(state, 1e6, params)
        assert not crossed and state.upper == n * (params.clip - params.reference)
    state, crossed = step(state, 1e6, params)
    assert [d for d, _ in crossed] == ["upper"] and state.upper == 0.0  # third: alarm, restart
    assert crossed[0][1] == pytest.approx(3 * (params.clip - params.reference))


def test_the_lower_side_sees_responses_below_the_model() -> None:
    state, crossed = CusumState(), []
    for _ in range(3):
        state, crossed = step(state, -4.0, CusumParams())
    assert [d for d, _ in crossed] == ["lower"] and state.n_passages == 3
