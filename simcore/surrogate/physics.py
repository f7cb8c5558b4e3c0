r"""Closed-form physics the predictive surrogate is built on: what it need not learn.

For a simply supported girder of span :math:`L`, flexural rigidity :math:`E I` and mass
:math:`m` per length, carrying a train of equal axle loads
:math:`P = (M_c + 2 M_b + 4 M_w) g / 4`:

- the first vertical frequency is :math:`f_1 = c_f \sqrt{E}`, with :math:`c_f` taken from the
  FE model at the bridge's own modulus (exact: the mass does not depend on :math:`E`);
- the speed parameter is :math:`K = v / (f_1 d)` with :math:`d` the car length, so the
  resonances of a train of equal cars sit at :math:`K = 1/i` (332 and 221 km/h for the
  paper's bridge at :math:`i = 2, 3`);
- the largest static mid-span deflection of the train is
  :math:`\delta_{st} = P S / (E I)`, with
  :math:`S = \max_{x_0} \sum_j a_j (3 L^2 - 4 a_j^2) / 48` over the train's positions
  (:math:`a_j` the distance of axle :math:`j` to the nearer support, axles on the span);
- a mode-1 acceleration scale is :math:`\omega_1^2 \delta_{st}`, which does not depend on
  :math:`E`.

Each output is predicted as a multiple of its reference: the displacement of
:math:`\delta_{st}`, the deck acceleration of :math:`\omega_1^2 \delta_{st}` and the vehicle
indices of 1 (no closed form). The network then learns only a dynamic amplification over
:math:`(K, \zeta, M_c, v)`, which is why the surrogate extrapolates in :math:`E` the way the
physics does.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray

from simcore.config import BridgeConfig, TrainBase
from simcore.constants import G
from simcore.montecarlo.schema import PARAMETER_COLUMNS

FloatArray = NDArray[np.float64]

#: How an output is normalised: by the static deflection, by :math:`\omega_1^2 \delta_{st}`,
#: or not at all.
ReferenceKind = Literal["static_deflection", "static_acceleration", "none"]
#: Reference of each known output.
OUTPUT_REFERENCES: dict[str, ReferenceKind] = {
    "max_midspan_displacement_m": "static_deflection",
    "max_midspan_displacement_under_track_m": "static_deflection",
    "max_deck_acceleration_m_s2": "static_acceleration",
}
#: Columns of the physics inputs :math:`u` of the networks.
PHYSICS_INPUTS: tuple[str, ...] = ("speed_parameter", "damping_ratio", "carbody_mass_kg",
                                   "speed_kmh")
#: Physics inputs each reference kind uses: the bridge responses depend on :math:`E` only
#: through :math:`K` and the reference; the vehicle indices also see the speed itself
#: (irregularity excitation).
REFERENCE_INPUTS: dict[ReferenceKind, tuple[int, ...]] = {
    "static_deflection": (0, 1, 2),
    "static_acceleration": (0, 1, 2),
    "none": (0, 1, 2, 3),
}


def reference_kind(output: str) -> ReferenceKind:
    """Normalisation of ``output`` (``"none"`` for the vehicle indices)."""
    return OUTPUT_REFERENCES.get(output, "none")


def static_influence_sum_m3(span_m: float, axle_positions_m: FloatArray,
                            n_positions: int = 4001) -> float:
    r""":math:`S = \max_{x_0} \sum_j a_j (3L^2 - 4a_j^2)/48` [m^3] over train positions.

    ``axle_positions_m`` are distances behind the first axle; :math:`x_0` runs from the first
    axle entering to the last leaving. Exact to the grid: the sum is piecewise cubic in
    :math:`x_0` and the grid step is below 1 cm for the paper's train.
    """
    positions = np.asarray(axle_positions_m, dtype=float)
    front = np.linspace(0.0, positions[-1] + span_m, n_positions)
    x = front[:, None] - positions[None, :]
    a = np.minimum(x, span_m - x)
    on = (x >= 0.0) & (x <= span_m)
    terms = np.where(on, a * (3 * span_m**2 - 4 * a**2) / 48.0, 0.0)
    return float(terms.sum(axis=1).max())


@dataclass(frozen=True)
class PhysicsScaling:
    """Constants of the closed forms for one bridge and one train geometry.

    Attributes
    ----------
    frequency_coeff : float
        :math:`c_f` [Hz Pa^-1/2] with :math:`f_1 = c_f \\sqrt{E}`.
    car_length_m : float
        Car length :math:`d` [m] of the speed parameter.
    static_coeff : float
        :math:`g S / (4 I)` [m Pa / kg]: :math:`\\delta_{st} = c_s (M_c + M_u) / E`.
    unsprung_mass_kg : float
        :math:`M_u = 2 M_b + 4 M_w` [kg] of one car.
    """

    frequency_coeff: float
    car_length_m: float
    static_coeff: float
    unsprung_mass_kg: float

    @classmethod
    def for_passage(cls, bridge: BridgeConfig, train: TrainBase) -> PhysicsScaling:
        """Constants of ``bridge`` (FE first vertical frequency) and ``train`` (car geometry).

        Raises
        ------
        ValueError
            If ``bridge`` is a continuous girder: the static closed form is the simply
            supported span's.
        """
        from simcore.bridge import BridgeModel
        from simcore.vehicle.axles import car_axle_offsets_m

        if bridge.span_m is None:
            raise ValueError(f"the surrogate's physics reference is the simply supported "
                             f"closed form; a continuous girder (spans_m = "
                             f"{list(bridge.span_lengths_m)}) has none yet")

        vertical = BridgeModel(bridge).all_modes.by_kind()["vertical"]
        offsets = car_axle_offsets_m(train)
        cars = 2 * train.half_car_length_m * np.arange(train.n_cars)
        positions = (cars[:, None] + offsets[None, :]).ravel()
        influence = static_influence_sum_m3(bridge.span_m, positions - positions[0])
        return cls(
            frequency_coeff=float(vertical[0] / np.sqrt(bridge.elastic_modulus_pa)),
            car_length_m=float(2 * train.half_car_length_m),
            static_coeff=float(G * influence / (4.0 * bridge.inertia_vertical_m4)),
            unsprung_mass_kg=2 * train.bogie_mass_kg + 4 * train.wheelset_mass_kg,
        )

    def frequency_hz(self, elastic_modulus_pa: FloatArray) -> FloatArray:
        """First vertical frequency :math:`f_1` [Hz]."""
        return self.frequency_coeff * np.sqrt(elastic_modulus_pa)

    def static_deflection_m(self, elastic_modulus_pa: FloatArray,
                            carbody_mass_kg: FloatArray) -> FloatArray:
        """Largest static mid-span deflection :math:`\\delta_{st}` [m] of the train."""
        return self.static_coeff * (carbody_mass_kg + self.unsprung_mass_kg) / elastic_modulus_pa

    def inputs(self, x: FloatArray) -> FloatArray:
        """Physics inputs ``(n, 4)`` :math:`(K, \\zeta, M_c, v)` from raw features ``(n, 4)``.

        ``x`` holds :data:`~simcore.montecarlo.schema.PARAMETER_COLUMNS` (E [Pa], damping
        [1], car-body mass [kg], speed [km/h]).
        """
        e, zeta, mass, speed = np.asarray(x, dtype=float).T
        k = speed / 3.6 / (self.frequency_hz(e) * self.car_length_m)
        return np.column_stack([k, zeta, mass, speed])

    def log_reference(self, x: FloatArray, kind: ReferenceKind) -> FloatArray:
        """:math:`\\ln` of the reference value of an output of ``kind`` (n,), output units."""
        e, _, mass, _ = np.asarray(x, dtype=float).T
        if kind == "static_deflection":
            return np.log(self.static_deflection_m(e, mass))
        if kind == "static_acceleration":
            omega2 = (2 * np.pi * self.frequency_coeff) ** 2  # times E gives omega_1^2
            return np.log(self.static_coeff * omega2 * (mass + self.unsprung_mass_kg))
        return np.zeros(len(e))

    def to_dict(self) -> dict[str, float]:
        """JSON form (recorded in the model card)."""
        return {
            "frequency_coeff": self.frequency_coeff,
            "car_length_m": self.car_length_m,
            "static_coeff": self.static_coeff,
            "unsprung_mass_kg": self.unsprung_mass_kg,
        }

    @classmethod
    def from_dict(cls, data: dict[str, float]) -> PhysicsScaling:
        """Inverse of :meth:`to_dict`."""
        return cls(**{name: float(data[name]) for name in (
            "frequency_coeff", "car_length_m", "static_coeff", "unsprung_mass_kg")})


__all__ = [
    "OUTPUT_REFERENCES",
    "PARAMETER_COLUMNS",
    "PHYSICS_INPUTS",
    "PhysicsScaling",
    "REFERENCE_INPUTS",
    "ReferenceKind",
    "reference_kind",
    "static_influence_sum_m3",
]
