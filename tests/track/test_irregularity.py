"""German track irregularities: RMS, spectrum, reproducibility (DESIGN.md ladder item 6)."""

import numpy as np
import pytest
import scipy.signal

from simcore.config import IrregularityConfig
from simcore.track.irregularity import COMPONENTS, SPECTRA, band_variance, generate_irregularity

#: Column of each component's values in TrackIrregularity.grid.
COLUMN = {"vertical": 0, "alignment": 3, "cross_level": 5, "gauge": 8}


@pytest.mark.parametrize("component,expected", [
    ("vertical", 2.07e-3), ("alignment", 1.50e-3), ("cross_level", 1.17e-3)])
def test_band_rms_matches_published_values(component, expected):
    rms = np.sqrt(band_variance(SPECTRA["german_low"], component, 1.0, 80.0))
    assert rms == pytest.approx(expected, rel=5e-3), f"{component} RMS over 1-80 m: {rms:.4g}"


@pytest.mark.parametrize("spectrum", ["german_low", "german_high"])
def test_rms_of_many_samples_within_3_percent_of_psd_integral(spectrum):
    cfg = IrregularityConfig(spectrum=spectrum)
    squares = {c: [] for c in COMPONENTS}
    for seed in range(12):
        section = generate_irregularity(cfg, 0.0, 1500.0, rng=seed).section()
        for c in COMPONENTS:
            squares[c].append(np.mean(section[:, COLUMN[c]] ** 2))
    for c in COMPONENTS:
        target = band_variance(SPECTRA[spectrum], c, 1.0, 80.0)
        rms, expected = np.sqrt(np.mean(squares[c])), np.sqrt(target)
        assert rms == pytest.approx(expected, rel=0.03), (
            f"{spectrum} {c}: sample RMS {rms:.4g} vs PSD integral {expected:.4g}")


def test_welch_psd_matches_target_within_15_percent_per_octave():
    cfg = IrregularityConfig()
    track = generate_irregularity(cfg, 0.0, 8000.0, rng=3)
    x = track.section()
    fs = 1.0 / track.dx_m
    for c in COMPONENTS:
        f, p = scipy.signal.welch(x[:, COLUMN[c]], fs=fs, nperseg=2**14)
        omega, s_omega = 2 * np.pi * f, p / (2 * np.pi)  # per cycle/m -> per rad/m
        for lo in (2 * np.pi / 40, 2 * np.pi / 20, 2 * np.pi / 10, 2 * np.pi / 5,
                   2 * np.pi / 2.5):
            band = (omega >= lo) & (omega < 2 * lo)
            ratio = np.trapezoid(s_omega[band], omega[band]) / np.trapezoid(
                SPECTRA["german_low"].psd(c, omega[band]), omega[band])
            assert ratio == pytest.approx(1.0, abs=0.15), (
                f"{c}: Welch/target power {ratio:.3f} in octave from {lo:.3f} rad/m")


def test_same_seed_same_profile_other_seed_other_profile():
    cfg = IrregularityConfig(seed=7)
    a = generate_irregularity(cfg, -150.0, 30.0)
    b = generate_irregularity(cfg, -150.0, 30.0)
    c = generate_irregularity(cfg.model_copy(update={"seed": 8}), -150.0, 30.0)
    np.testing.assert_array_equal(a.grid, b.grid, err_msg="same seed must give the same profile")
    assert not np.allclose(a.grid, c.grid), "another seed must give another profile"


def test_derivative_channels_match_finite_differences():
    track = generate_irregularity(IrregularityConfig(), 0.0, 200.0, rng=1)
    h = track.dx_m  # central differences on the synthesis grid: error < 0.3 % at 1 m
    x = track.x0_m + h * np.arange(2000, 9000, 7)
    fd = (track.at(x + h) - track.at(x - h)) / (2 * h)
    values = track.at(x)
    for value, slope, name in ((0, 1, "vertical"), (1, 2, "vertical slope"), (3, 4, "alignment"),
                               (5, 6, "cross-level"), (6, 7, "cross-level slope"),
                               (8, 9, "gauge")):
        np.testing.assert_allclose(values[:, slope], fd[:, value], rtol=0,
                                   atol=1e-2 * np.abs(values[:, slope]).max(),
                                   err_msg=f"d/dx of {name}")


def test_none_gives_zeros_and_zero_statistics():
    track = generate_irregularity(IrregularityConfig(spectrum="none"), -100.0, 30.0)
    assert not track.grid.any(), "spectrum 'none' must give a zero profile"
    assert all(v == 0.0 for v in track.statistics().values()), "statistics of a smooth track"


def test_statistics_keys_and_values():
    track = generate_irregularity(IrregularityConfig(), -150.0, 30.0)
    stats = track.statistics()
    assert set(stats) == {
        "irregularity_vertical_mean_m", "irregularity_vertical_std_m",
        "irregularity_lateral_mean_m", "irregularity_lateral_std_m",
        "irregularity_torsional_mean_rad", "irregularity_torsional_std_rad"}, "result keys"
    section = track.section()
    assert stats["irregularity_vertical_std_m"] == pytest.approx(np.std(section[:, 0]),
                                                                 rel=1e-12), "vertical std"
    assert 5e-4 < stats["irregularity_vertical_std_m"] < 5e-3, "plausible vertical std"
