r"""Random track irregularities from the German high-speed spectra (DESIGN.md section 4).

One-sided power spectral densities in the spatial circular frequency :math:`\Omega` [rad/m]
(variance :math:`\sigma^2 = \int S\, d\Omega`), Zhai & Xia (2011):

.. math::

    S_v(\Omega) = \frac{A_v \Omega_c^2}{(\Omega^2 + \Omega_r^2)(\Omega^2 + \Omega_c^2)}, \qquad
    S_a(\Omega) = \frac{A_a \Omega_c^2}{(\Omega^2 + \Omega_r^2)(\Omega^2 + \Omega_c^2)},

    S_c(\Omega) = \frac{(A_v / b^2)\, \Omega_c^2 \Omega^2}
                       {(\Omega^2 + \Omega_r^2)(\Omega^2 + \Omega_c^2)(\Omega^2 + \Omega_s^2)},
    \qquad
    S_g(\Omega) = \frac{A_g \Omega_c^2 \Omega^2}
                       {(\Omega^2 + \Omega_r^2)(\Omega^2 + \Omega_c^2)(\Omega^2 + \Omega_s^2)},

for the vertical profile :math:`z_v` [m], alignment :math:`y_a` [m], cross-level angle
:math:`c` [rad] and gauge :math:`g` [m]. A sample is the trigonometric series

.. math:: r(x) = \sum_k \sqrt{2 S(\Omega_k) \Delta\Omega}\, \cos(\Omega_k x + \varphi_k)

over the FFT frequencies inside the wavelength band, with independent uniform phases
:math:`\varphi_k` from a seeded :class:`numpy.random.Generator`, synthesised by an inverse FFT
on a grid of :data:`POINTS_PER_MIN_WAVELENGTH` points per shortest wavelength. The x-derivatives
are synthesised the same way (factors :math:`i\Omega`, :math:`-\Omega^2`), so rail velocities
and accelerations of a wheel running at speed :math:`V` are exact: :math:`d/dt = V\, d/dx`.
Rail profiles (``y`` to the right, ``z`` downward, ``b`` half the contact distance):

.. math::

    z_{L,R} = z_v \mp b\, c, \qquad y_{L,R} = y_a \mp g / 2 .
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simcore.config import IrregularityConfig

#: Grid points per shortest kept wavelength (linear interpolation error < 0.2 % there).
POINTS_PER_MIN_WAVELENGTH = 50
#: The synthesis period is at least this multiple of the sampled length, so that the sample
#: mean over the run is not forced to zero by periodicity.
PERIOD_FACTOR = 1.5
#: Channels of :meth:`TrackIrregularity.at`, in order.
CHANNELS = ("vertical", "vertical_dx", "vertical_dxx", "alignment", "alignment_dx",
            "cross_level", "cross_level_dx", "cross_level_dxx", "gauge", "gauge_dx")


@dataclass(frozen=True)
class GermanSpectrum:
    """Parameters of a German track spectrum."""

    vertical_m_rad: float  #: A_v [m rad]
    alignment_m_rad: float  #: A_a [m rad]
    gauge_m_rad: float  #: A_g [m rad]
    omega_c_rad_m: float = 0.8246  #: Omega_c [rad/m]
    omega_r_rad_m: float = 0.0206  #: Omega_r [rad/m]
    omega_s_rad_m: float = 0.4380  #: Omega_s [rad/m]
    half_gauge_m: float = 0.75  #: b [m], half the contact distance

    def _base(self, omega: np.ndarray) -> np.ndarray:
        w2 = np.asarray(omega, dtype=float) ** 2
        return self.omega_c_rad_m**2 / ((w2 + self.omega_r_rad_m**2)
                                        * (w2 + self.omega_c_rad_m**2))

    def _level(self, omega: np.ndarray) -> np.ndarray:
        w2 = np.asarray(omega, dtype=float) ** 2
        return self._base(omega) * w2 / (w2 + self.omega_s_rad_m**2)

    def vertical(self, omega: np.ndarray) -> np.ndarray:
        """S_v [m^2/(rad/m)]."""
        return self.vertical_m_rad * self._base(omega)

    def alignment(self, omega: np.ndarray) -> np.ndarray:
        """S_a [m^2/(rad/m)]."""
        return self.alignment_m_rad * self._base(omega)

    def cross_level(self, omega: np.ndarray) -> np.ndarray:
        """S_c of the cross-level angle [rad^2/(rad/m)]."""
        return self.vertical_m_rad / self.half_gauge_m**2 * self._level(omega)

    def gauge(self, omega: np.ndarray) -> np.ndarray:
        """S_g [m^2/(rad/m)]."""
        return self.gauge_m_rad * self._level(omega)

    def psd(self, component: str, omega: np.ndarray) -> np.ndarray:
        """PSD of ``component`` in {"vertical", "alignment", "cross_level", "gauge"}."""
        return {"vertical": self.vertical, "alignment": self.alignment,
                "cross_level": self.cross_level, "gauge": self.gauge}[component](omega)


#: Low- and high-interference German spectra (Zhai & Xia 2011).
SPECTRA: dict[str, GermanSpectrum] = {
    "german_low": GermanSpectrum(4.032e-7, 2.119e-7, 5.32e-8),
    "german_high": GermanSpectrum(1.080e-6, 6.125e-7, 1.032e-7),
}
COMPONENTS = ("vertical", "alignment", "cross_level", "gauge")


def band_variance(spectrum: GermanSpectrum, component: str, min_wavelength_m: float,
                  max_wavelength_m: float, n_points: int = 20001) -> float:
    r"""Target variance :math:`\int_{2\pi/\lambda_{max}}^{2\pi/\lambda_{min}} S\, d\Omega`."""
    omega = np.geomspace(2 * np.pi / max_wavelength_m, 2 * np.pi / min_wavelength_m, n_points)
    return float(np.trapezoid(spectrum.psd(component, omega), omega))


@dataclass(frozen=True)
class TrackIrregularity:
    """One irregularity sample on a uniform grid ``x0 + i dx`` [m].

    ``grid`` holds the :data:`CHANNELS` (values and x-derivatives), shape ``(n, 10)``.
    """

    x0_m: float
    dx_m: float
    grid: np.ndarray
    sample_start_m: float  #: start of the section the statistics describe [m]
    sample_end_m: float  #: its end [m]
    min_wavelength_m: float
    max_wavelength_m: float

    def at(self, x_m: np.ndarray) -> np.ndarray:
        """All :data:`CHANNELS` at positions ``x_m`` (linear interpolation), ``x.shape + (10,)``."""
        x = np.asarray(x_m, dtype=float)
        u = (x - self.x0_m) / self.dx_m
        i = np.clip(np.floor(u).astype(int), 0, self.grid.shape[0] - 2)
        f = (u - i)[..., None]
        return self.grid[i] * (1.0 - f) + self.grid[i + 1] * f

    def section(self) -> np.ndarray:
        """Grid values inside the sampled section, ``(n_section, 10)``."""
        x = self.x0_m + self.dx_m * np.arange(self.grid.shape[0])
        return self.grid[(x >= self.sample_start_m) & (x <= self.sample_end_m)]

    def statistics(self) -> dict[str, float]:
        """Mean and standard deviation of the vertical, lateral and torsional samples.

        Lateral is the alignment, torsional the cross-level angle, over the sampled section.
        """
        s = self.section()
        out: dict[str, float] = {}
        for name, col, unit in (("vertical", 0, "m"), ("lateral", 3, "m"),
                                ("torsional", 5, "rad")):
            out[f"irregularity_{name}_mean_{unit}"] = float(np.mean(s[:, col]))
            out[f"irregularity_{name}_std_{unit}"] = float(np.std(s[:, col]))
        return out


def generate_irregularity(
    config: IrregularityConfig,
    start_m: float,
    end_m: float,
    rng: np.random.Generator | int | None = None,
) -> TrackIrregularity:
    """Sample the configured spectrum over ``[start_m, end_m]``.

    Parameters
    ----------
    config : IrregularityConfig
        Spectrum, seed and wavelength band; ``"none"`` gives a zero profile.
    start_m, end_m : float
        Track section the train runs over [m].
    rng : Generator, int or None
        Random source; ``None`` uses ``config.seed``.

    Returns
    -------
    TrackIrregularity
        The sample with its x-derivatives.
    """
    if end_m <= start_m:
        raise ValueError(f"end_m ({end_m}) must exceed start_m ({start_m})")
    dx = config.min_wavelength_m / POINTS_PER_MIN_WAVELENGTH
    n_min = int(np.ceil(max(PERIOD_FACTOR * (end_m - start_m), config.max_wavelength_m) / dx))
    n = 1 << int(np.ceil(np.log2(n_min + 2)))
    x0 = start_m - 0.5 * (n * dx - (end_m - start_m))
    grid = np.zeros((n, len(CHANNELS)))
    if config.spectrum != "none":
        spectrum = SPECTRA[config.spectrum]
        generator = np.random.default_rng(config.seed if rng is None else rng)
        omega = 2 * np.pi * np.fft.rfftfreq(n, dx)
        d_omega = 2 * np.pi / (n * dx)
        band = (omega >= 2 * np.pi / config.max_wavelength_m) & (
            omega <= 2 * np.pi / config.min_wavelength_m)
        # a phase shift by x0 puts grid point 0 at x0 (the series is in absolute x)
        shift = np.exp(1j * omega * x0)
        columns = {"vertical": (0, 3), "alignment": (3, 2), "cross_level": (5, 3),
                   "gauge": (8, 2)}
        for component in COMPONENTS:
            phases = generator.uniform(0.0, 2 * np.pi, omega.size)
            amp = np.where(band, np.sqrt(2.0 * spectrum.psd(component, omega) * d_omega), 0.0)
            coeff = 0.5 * n * amp * np.exp(1j * phases) * shift
            col, n_deriv = columns[component]
            for d in range(n_deriv):
                grid[:, col + d] = np.fft.irfft(coeff * (1j * omega) ** d, n)
    return TrackIrregularity(x0, dx, grid, start_m, end_m, config.min_wavelength_m,
                             config.max_wavelength_m)
