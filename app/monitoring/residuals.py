"""Standardised residuals of measured responses.

One passage's response is lognormal, :math:`\\ln y \\sim N(\\mu, \\sigma^2)`, with
:math:`\\sigma^2 = \\sigma_a^2 + \\sigma_e^2` (irregularity scatter and surrogate error). A
sensor adds a Gaussian error of standard deviation :math:`s(y) = \\sqrt{a^2 + (r y)^2}`; on
the log scale (delta method at the measured value :math:`y_m`) that is
:math:`\\sigma_n^2 = (a / y_m)^2 + r^2`. The standardised residual is

.. math::  z = \\frac{\\ln y_m - \\mu}{\\sqrt{\\sigma^2 + \\sigma_n^2}},

standard normal while the bridge behaves like its model.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class SensorNoise:
    """Standard deviation of one measurement :math:`y`: :math:`\\sqrt{a^2 + (r y)^2}`."""

    #: :math:`a`, in the output's unit.
    absolute: float
    #: :math:`r`, 1 (a fraction of the value).
    relative: float


def log_noise_variance(measured: float, noise: SensorNoise) -> float:
    """:math:`\\sigma_n^2` of a measurement ``measured`` (> 0, output unit) with the sensor's
    absolute ``a`` and relative ``r`` standard deviations."""
    return (noise.absolute / measured) ** 2 + noise.relative**2


def standardised_residual(
    measured: float, log_location: float, log_scale: float, noise: SensorNoise
) -> float:
    """z of ``measured`` against :math:`N(\\mu, \\sigma^2)` on the log scale plus sensor noise."""
    return (math.log(measured) - log_location) / math.sqrt(
        log_scale**2 + log_noise_variance(measured, noise)
    )
