r"""One mass on a spring and a dashpot riding on a massless contact point (the VBI-2D vehicle).

With :math:`z` the mass's displacement from static equilibrium and :math:`r` the rail's
(both downward positive) at the contact point,

.. math::

    m \ddot z + c (\dot z - \dot r) + k (z - r) = 0, \qquad
    P = m g + k (z - r) + c (\dot z - \dot r) = m g - m \ddot z,

where :math:`P` is the downward contact force on the rail.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simcore.config import SprungMassTrain, TrainBase
from simcore.constants import G


@dataclass(frozen=True)
class SprungMass:
    """Parameters of the sprung mass."""

    mass_kg: float
    stiffness_n_m: float
    damping_n_s_m: float

    @classmethod
    def from_config(cls, train: TrainBase) -> SprungMass:
        """The sprung mass of a ``sprung_mass`` train config.

        Raises
        ------
        ValueError
            If ``train`` is the config of another train model.
        """
        if not isinstance(train, SprungMassTrain):
            raise ValueError(f"train.model = {train.model!r} has no sprung mass")
        return cls(train.mass_kg, train.stiffness_n_m, train.damping_n_s_m)

    @property
    def weight_n(self) -> float:
        """Static contact force m g [N]."""
        return self.mass_kg * G

    @property
    def omega_rad_s(self) -> float:
        """Natural circular frequency on a rigid rail, sqrt(k/m) [rad/s]."""
        return float(np.sqrt(self.stiffness_n_m / self.mass_kg))

    @property
    def damping_ratio(self) -> float:
        """c / (2 sqrt(k m)) [-]."""
        return self.damping_n_s_m / (2.0 * np.sqrt(self.stiffness_n_m * self.mass_kg))

    def base_excitation(self, rail_m: np.ndarray, rail_velocity_m_s: np.ndarray) -> np.ndarray:
        """Force on the mass per unit mass from the rail motion, (k r + c r') / m [m/s^2]."""
        return (self.stiffness_n_m * rail_m + self.damping_n_s_m * rail_velocity_m_s) / self.mass_kg

    def contact_force_n(
        self, z_m: np.ndarray, z_velocity_m_s: np.ndarray, rail_m: np.ndarray,
        rail_velocity_m_s: np.ndarray,
    ) -> np.ndarray:
        """Downward contact force P = m g + k (z - r) + c (z' - r') [N]."""
        return (self.weight_n + self.stiffness_n_m * (z_m - rail_m)
                + self.damping_n_s_m * (z_velocity_m_s - rail_velocity_m_s))
