"""Parameters of one 31-DOF car (paper Table 1) as a frozen dataclass in SI units."""

from __future__ import annotations

from dataclasses import dataclass, replace

from simcore.config import TrainBase
from simcore.constants import G


@dataclass(frozen=True)
class CarParameters:
    """Masses, inertias, suspensions and geometry of one four-axle car (Table 1).

    Stiffness and damping values are per spring: primary per axle box (two per wheelset),
    secondary per side of a bogie (two per bogie), as in Zhai's 31-DOF car.
    """

    carbody_mass_kg: float  #: M_c
    carbody_roll_inertia_kg_m2: float  #: J_cx
    carbody_pitch_inertia_kg_m2: float  #: J_cy
    carbody_yaw_inertia_kg_m2: float  #: J_cz
    bogie_mass_kg: float  #: M_g
    bogie_roll_inertia_kg_m2: float
    bogie_pitch_inertia_kg_m2: float
    bogie_yaw_inertia_kg_m2: float
    wheelset_mass_kg: float  #: M_w
    wheelset_roll_inertia_kg_m2: float  #: J_wx
    wheelset_yaw_inertia_kg_m2: float  #: J_wz
    primary_vertical_stiffness_n_m: float
    primary_lateral_stiffness_n_m: float
    primary_longitudinal_stiffness_n_m: float
    secondary_vertical_stiffness_n_m: float
    secondary_lateral_stiffness_n_m: float
    #: Air springs are isotropic in the horizontal plane: taken equal to the lateral value.
    secondary_longitudinal_stiffness_n_m: float
    primary_vertical_damping_n_s_m: float
    primary_lateral_damping_n_s_m: float
    secondary_vertical_damping_n_s_m: float
    secondary_lateral_damping_n_s_m: float
    half_wheelbase_m: float  #: d1
    half_bogie_distance_m: float  #: d2
    half_car_length_m: float  #: d3
    half_primary_span_m: float  #: d4
    half_secondary_span_m: float  #: d5
    wheel_radius_m: float  #: r_w
    bogie_to_wheelset_height_m: float  #: d6, bogie centre above the wheelset axle
    secondary_to_bogie_height_m: float  #: d7, secondary suspension above the bogie centre
    carbody_to_secondary_height_m: float  #: d8, car-body centre above the secondary suspension
    half_contact_distance_m: float  #: b0, half the lateral distance of the contact points
    creep_longitudinal_n: float  #: f11 at the reference wheel load
    creep_lateral_n: float  #: f22
    creep_lateral_spin_n_m: float  #: f23
    creep_spin_n_m2: float  #: f33
    creep_reference_wheel_load_n: float

    @property
    def total_mass_kg(self) -> float:
        """Car-body, two bogies and four wheelsets [kg]."""
        return self.carbody_mass_kg + 2 * self.bogie_mass_kg + 4 * self.wheelset_mass_kg

    @property
    def static_wheel_load_n(self) -> float:
        """Static vertical load of one wheel, total weight / 8 [N]."""
        return self.total_mass_kg * G / 8.0

    @classmethod
    def from_config(cls, train: TrainBase, carbody_mass_kg: float) -> CarParameters:
        """Parameters of one car of ``train`` with its own car-body mass [kg]."""
        t = train
        return cls(
            carbody_mass_kg=float(carbody_mass_kg),
            carbody_roll_inertia_kg_m2=t.carbody_roll_inertia_kg_m2,
            carbody_pitch_inertia_kg_m2=t.carbody_pitch_inertia_kg_m2,
            carbody_yaw_inertia_kg_m2=t.carbody_yaw_inertia_kg_m2,
            bogie_mass_kg=t.bogie_mass_kg,
            bogie_roll_inertia_kg_m2=t.bogie_roll_inertia_kg_m2,
            bogie_pitch_inertia_kg_m2=t.bogie_pitch_inertia_kg_m2,
            bogie_yaw_inertia_kg_m2=t.bogie_yaw_inertia_kg_m2,
            wheelset_mass_kg=t.wheelset_mass_kg,
            wheelset_roll_inertia_kg_m2=t.wheelset_roll_inertia_kg_m2,
            wheelset_yaw_inertia_kg_m2=t.wheelset_yaw_inertia_kg_m2,
            primary_vertical_stiffness_n_m=t.primary_vertical_stiffness_n_m,
            primary_lateral_stiffness_n_m=t.primary_lateral_stiffness_n_m,
            primary_longitudinal_stiffness_n_m=t.primary_longitudinal_stiffness_n_m,
            secondary_vertical_stiffness_n_m=t.secondary_vertical_stiffness_n_m,
            secondary_lateral_stiffness_n_m=t.secondary_lateral_stiffness_n_m,
            secondary_longitudinal_stiffness_n_m=t.secondary_lateral_stiffness_n_m,
            primary_vertical_damping_n_s_m=t.primary_vertical_damping_n_s_m,
            primary_lateral_damping_n_s_m=t.primary_lateral_damping_n_s_m,
            secondary_vertical_damping_n_s_m=t.secondary_vertical_damping_n_s_m,
            secondary_lateral_damping_n_s_m=t.secondary_lateral_damping_n_s_m,
            half_wheelbase_m=t.half_wheelbase_m,
            half_bogie_distance_m=t.half_bogie_distance_m,
            half_car_length_m=t.half_car_length_m,
            half_primary_span_m=t.half_primary_span_m,
            half_secondary_span_m=t.half_secondary_span_m,
            wheel_radius_m=t.wheel_radius_m,
            bogie_to_wheelset_height_m=t.bogie_to_wheelset_height_m,
            secondary_to_bogie_height_m=t.secondary_to_bogie_height_m,
            carbody_to_secondary_height_m=t.carbody_to_secondary_height_m,
            half_contact_distance_m=0.5 * t.track_gauge_m,
            creep_longitudinal_n=t.creep_longitudinal_n,
            creep_lateral_n=t.creep_lateral_n,
            creep_lateral_spin_n_m=t.creep_lateral_spin_n_m,
            creep_spin_n_m2=t.creep_spin_n_m2,
            creep_reference_wheel_load_n=t.creep_reference_wheel_load_n,
        )

    def stiffened(self, factor: float) -> CarParameters:
        """The same car with every suspension stiffness multiplied by ``factor``."""
        return replace(
            self,
            primary_vertical_stiffness_n_m=self.primary_vertical_stiffness_n_m * factor,
            primary_lateral_stiffness_n_m=self.primary_lateral_stiffness_n_m * factor,
            primary_longitudinal_stiffness_n_m=self.primary_longitudinal_stiffness_n_m * factor,
            secondary_vertical_stiffness_n_m=self.secondary_vertical_stiffness_n_m * factor,
            secondary_lateral_stiffness_n_m=self.secondary_lateral_stiffness_n_m * factor,
            secondary_longitudinal_stiffness_n_m=(
                self.secondary_longitudinal_stiffness_n_m * factor),
        )
