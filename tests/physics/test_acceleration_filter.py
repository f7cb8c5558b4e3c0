"""Deck-acceleration band (EN 1990 A2, A2.4.4.2.1): every mode up to
f_max = max(30 Hz, 1.5 f1, f3) counts fully; the low-pass filter cuts above it."""

import logging

import numpy as np
import pytest

from simcore.bridge import BridgeModel
from simcore.config import PassageConfig
from simcore.coupling.bridge_response import (
    acceleration_band_hz,
    acceleration_cutoff_hz,
    lowpass,
    select_basis,
)

DT = 5e-4


@pytest.fixture(scope="module")
def bridge():
    return BridgeModel(PassageConfig().bridge)


def _gain(frequency_hz: float, cutoff_hz: float) -> float:
    """Amplitude of a filtered 4 s unit sinusoid, away from the record's edges."""
    t = np.arange(0.0, 4.0, DT)
    filtered = lowpass(np.sin(2 * np.pi * frequency_hz * t), DT, cutoff_hz)
    return float(np.abs(filtered[t.size // 4: 3 * t.size // 4]).max())


def test_band_edge_is_the_third_vertical_frequency(bridge):
    modes = bridge.all_modes
    vertical = modes.frequencies_hz[np.array(modes.kinds) == "vertical"]
    assert acceleration_band_hz(bridge) == pytest.approx(
        max(30.0, 1.5 * vertical[0], vertical[2]), rel=1e-12), "f_max = max(30, 1.5 f1, f3)"
    assert acceleration_band_hz(bridge) == pytest.approx(vertical[2], rel=1e-12), (
        "f3 governs the default bridge")
    assert acceleration_band_hz(bridge) == pytest.approx(66.4, abs=0.05), "f3 = 66.4 Hz"


def test_a_mode_at_f3_passes_the_filter_fully(bridge):
    f3, cutoff = acceleration_band_hz(bridge), acceleration_cutoff_hz(bridge)
    gain = _gain(f3, cutoff)
    assert gain >= 0.97, f"sinusoid at f3 = {f3:.1f} Hz passes at {gain:.4f} (cut-off {cutoff})"
    assert gain <= 1.0 + 1e-6, f"a low-pass must not amplify: gain {gain:.6f}"
    assert _gain(0.5 * f3, cutoff) == pytest.approx(1.0, abs=1e-3), "half the band: gain 1"


def test_frequencies_well_above_the_cut_off_are_attenuated(bridge):
    cutoff = acceleration_cutoff_hz(bridge)
    assert _gain(cutoff, cutoff) == pytest.approx(0.5, abs=5e-3), "zero-phase: 0.5 at f_c"
    assert _gain(2.0 * cutoff, cutoff) < 0.01, "twice the cut-off: below 1 %"
    assert _gain(3.0 * cutoff, cutoff) < 1e-3, "three times the cut-off: below 0.1 %"


def test_default_basis_keeps_every_mode_the_filter_passes(bridge, caplog):
    cutoff = acceleration_cutoff_hz(bridge)
    with caplog.at_level(logging.WARNING, logger="simcore.coupling.bridge_response"):
        basis = select_basis(bridge, PassageConfig().solver.n_modes)
    assert not caplog.records, f"default basis warned: {caplog.text}"
    left_out = bridge.all_modes.frequencies_hz[basis.size]
    assert left_out > cutoff, (
        f"first mode left out {left_out:.1f} Hz must lie above the cut-off {cutoff:.1f} Hz")
    assert basis.band_hz == pytest.approx(acceleration_band_hz(bridge), rel=1e-12), "band"
    assert basis.cutoff_hz == pytest.approx(cutoff, rel=1e-12), "cut-off"


def test_too_few_modes_are_reported(bridge, caplog):
    with caplog.at_level(logging.WARNING, logger="simcore.coupling.bridge_response"):
        select_basis(bridge, 10)
    assert "misses part of its band" in caplog.text, "10 modes end at 82 Hz, below 106 Hz"


def test_cut_off_at_or_above_nyquist_leaves_the_signal_unchanged(caplog):
    signal = np.sin(np.linspace(0.0, 10.0, 200))
    with caplog.at_level(logging.WARNING, logger="simcore.coupling.bridge_response"):
        out = lowpass(signal, 5e-3, 106.2)
    np.testing.assert_array_equal(out, signal, err_msg="Nyquist 100 Hz < cut-off: unfiltered")
    assert "skipped" in caplog.text, "skipping the filter must be logged"
