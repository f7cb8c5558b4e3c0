"""The predictive surrogate: closed-form physics, lognormal fit, ONNX graph, no saturation."""

from pathlib import Path

import numpy as np
import onnxruntime as ort
import pytest

from simcore.bridge import BridgeModel
from simcore.config import BridgeConfig, Car31Train
from simcore.constants import G
from simcore.montecarlo.dataset import read_dataset
from simcore.montecarlo.schema import DEFAULT_OUTPUTS, PARAMETER_COLUMNS
from simcore.surrogate.physics import PhysicsScaling
from simcore.surrogate.predictive import PredictiveSurrogate
from simcore.surrogate.predictive_onnx import OUTPUT_NAMES, predictive_onnx_model
from simcore.vehicle.axles import axle_layout

REPO = Path(__file__).resolve().parents[2]
TRAINING = REPO / "models" / "paper-23m" / "datasets" / "envelope-n2000-seed1.csv"
#: Default code limits of the six outputs (L/1600 of 23.1 m; EN 1990 A2; TB 10621).
LIMITS = {
    "max_midspan_displacement_m": 23.1 / 1600,
    "max_deck_acceleration_m_s2": 5.0,
    "max_wheel_unloading_rate": 0.6,
    "max_derailment_coefficient": 0.8,
    "max_carbody_vertical_acceleration_m_s2": 1.3,
    "max_carbody_lateral_acceleration_m_s2": 1.0,
}


@pytest.fixture(scope="module")
def physics() -> PhysicsScaling:
    return PhysicsScaling.for_passage(BridgeConfig(), Car31Train())


@pytest.fixture(scope="module")
def fitted() -> tuple[PredictiveSurrogate, np.ndarray, np.ndarray]:
    """A small real fit: 600 committed car31 passages, small networks."""
    data = read_dataset(TRAINING)
    x, y = data.matrix(list(PARAMETER_COLUMNS)), data.matrix(list(DEFAULT_OUTPUTS))
    model = PredictiveSurrogate(hidden=4, variance_hidden=2, max_epochs=60, random_state=0)
    model.fit(x[:500], y[:500]).calibrate(x[500:600], y[500:600])
    return model, x[600:900], y[600:900]


def test_first_frequency_is_the_closed_form(physics) -> None:
    bridge = BridgeConfig()
    closed = np.pi / (2 * bridge.span_m**2) * np.sqrt(
        bridge.elastic_modulus_pa * bridge.inertia_vertical_m4 / bridge.mass_per_length_kg_m
    )
    for e in (1.5e10, 3.45e10, 5e10):
        scaled = BridgeConfig(elastic_modulus_pa=e)
        closed_e = closed * np.sqrt(e / bridge.elastic_modulus_pa)
        np.testing.assert_allclose(physics.frequency_hz(e), closed_e, rtol=5e-3,
                                   err_msg=f"f1 at E = {e:g} Pa vs pi/(2L^2) sqrt(EI/m)")
        fe = BridgeModel(scaled).all_modes.by_kind()["vertical"][0]
        np.testing.assert_allclose(physics.frequency_hz(e), fe, rtol=1e-9,
                                   err_msg="f1 scales as sqrt(E) in the FE model")


def test_speed_parameter_puts_the_resonances_at_one_over_i(physics) -> None:
    f1 = float(physics.frequency_hz(3.45e10))
    for order in (2, 3):
        speed_kmh = 3.6 * f1 * 25.0 / order
        u = physics.inputs(np.array([[3.45e10, 0.02, 44000.0, speed_kmh]]))
        np.testing.assert_allclose(u[0, 0], 1 / order, rtol=1e-12,
                                   err_msg=f"K = v/(f1 d) = 1/{order} at {speed_kmh:.0f} km/h")
    assert 330 < 3.6 * f1 * 25.0 / 2 < 334, "second resonance of the paper's bridge ~332 km/h"


def test_static_deflection_equals_the_fe_static_solution(physics) -> None:
    """The closed-form maximum over the train positions against FE static solves."""
    bridge, train = BridgeConfig(), Car31Train(carbody_mass_kg=44000.0)
    model = BridgeModel(bridge)
    positions, loads = axle_layout(train)
    middle = model.midspan_rows()[0]
    best = 0.0
    for front in np.linspace(0.0, positions[-1] + bridge.span_m, 1201):
        x = front - positions
        on = (x >= 0) & (x <= bridge.span_m)
        if not on.any():
            continue
        force = _nodal_vertical_load(model, x[on], loads[on])
        best = max(best, abs(float(middle @ model.static_deflection(force))))
    expected = physics.static_deflection_m(3.45e10, 44000.0)
    per_axle = (44000.0 + 2 * 3200.0 + 4 * 2400.0) * G / 4
    assert np.isclose(loads[0], per_axle), "equal axle loads (Mc + 2Mb + 4Mw) g / 4"
    np.testing.assert_allclose(expected, best, rtol=5e-3,
                               err_msg="static deflection P S/(EI) vs the FE model")


def _nodal_vertical_load(model: BridgeModel, x_m: np.ndarray, loads_n: np.ndarray) -> np.ndarray:
    """Consistent nodal load vector (free DOFs) of vertical point loads at ``x_m``."""
    shapes = model.point_shapes(x_m)
    return loads_n @ shapes.w


def test_onnx_graph_equals_the_estimator(fitted) -> None:
    model, x, _ = fitted
    session = ort.InferenceSession(predictive_onnx_model(model).SerializeToString())
    rng = np.random.default_rng(0)
    wide = np.column_stack([rng.uniform(5e9, 8e10, 200), rng.uniform(0.002, 0.1, 200),
                            rng.uniform(1e4, 9e4, 200), rng.uniform(50, 600, 200)])
    queries = np.vstack([x, wide])
    got = dict(zip(OUTPUT_NAMES, session.run(list(OUTPUT_NAMES), {"features": queries}),
                   strict=True))
    dist = model.predict_distribution(queries)
    wanted = {"responses": dist.expected, "log_location": dist.log_location,
              "log_scale_passage": dist.log_scale_passage, "log_scale": dist.log_scale}
    for name, value in wanted.items():
        np.testing.assert_allclose(got[name], value, rtol=1e-9, atol=1e-12,
                                   err_msg=f"ONNX {name} equals the estimator (also far out)")
        assert got[name].shape == (len(queries), 6) and got[name].dtype == np.float64


def test_no_output_saturates(fitted) -> None:
    """Every output can reach 3x its limit: the power law carries the trend beyond the data."""
    model, _, _ = fitted
    session = ort.InferenceSession(predictive_onnx_model(model).SerializeToString())
    rays = []
    for e, zeta, mass, speed in [(3.45e10, 0.02, 44000.0, 300.0)]:
        for factor in np.geomspace(1.0, 1e4, 60):
            rays += [[e / factor, zeta, mass, speed], [e, zeta / factor, mass, speed],
                     [e, zeta, mass * factor, speed], [e, zeta, mass, speed * factor],
                     [e, zeta, mass / factor, speed], [e, zeta * factor, mass, speed]]
    expected = session.run(["responses"], {"features": np.array(rays)})[0]
    for k, name in enumerate(DEFAULT_OUTPUTS):
        assert np.nanmax(expected[:, k]) > 3 * LIMITS[name], (
            f"{name} never exceeds 3x its limit {LIMITS[name]}: max {np.nanmax(expected[:, k])}")


def test_lognormal_fit_is_calibrated_on_held_out_passages(fitted) -> None:
    model, x, y = fitted
    dist = model.predict_distribution(x)
    low, high = dist.quantile(0.05), dist.quantile(0.95)
    coverage = np.mean((y >= low) & (y <= high), axis=0)
    assert np.all((coverage > 0.8) & (coverage < 0.97)), f"90 % intervals cover {coverage}"
    assert np.all(model.surrogate_log_std_ >= 0), "the surrogate's own error is a std"
    assert np.all(dist.log_scale >= dist.log_scale_passage), "sigma includes sigma_a"


def test_targets_must_be_positive() -> None:
    x = np.tile([[3.45e10, 0.02, 44000.0, 300.0]], (20, 1))
    with pytest.raises(ValueError, match="positive"):
        PredictiveSurrogate(outputs=("max_midspan_displacement_m",)).fit(x, np.zeros((20, 1)))
