r"""A train of 31-DOF cars: per-car parameters, wheelset layout and static loads.

Cars are independent (paper 2.1, assumption a): no coupler forces. Every car has its own
car-body mass; cars with equal parameters share one set of matrices. Wheelset positions
follow the car geometry of :mod:`simcore.vehicle.axles` (car length :math:`2 d_3`, bogies at
:math:`\pm d_2`, wheelsets at :math:`\pm d_1` from the bogie centre).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from simcore.config import TrainBase
from simcore.vehicle.axles import car_axle_offsets_m
from simcore.vehicle.car31 import Car31
from simcore.vehicle.parameters import CarParameters

WHEELSETS_PER_CAR = 4


@dataclass(frozen=True)
class Train31:
    """Cars of a train at one speed, front to rear."""

    cars: tuple[Car31, ...]
    #: Distance of every wheelset behind the first one [m], (4 * n_cars,).
    wheelset_offsets_m: np.ndarray

    @classmethod
    def from_config(cls, train: TrainBase, speed_m_s: float,
                    stiffness_factor: float = 1.0) -> Train31:
        """The configured train; ``stiffness_factor`` scales every suspension stiffness."""
        cache: dict[float, Car31] = {}
        cars = []
        for mass in train.carbody_masses_kg():
            if mass not in cache:
                params = CarParameters.from_config(train, mass)
                if stiffness_factor != 1.0:
                    params = params.stiffened(stiffness_factor)
                cache[mass] = Car31(params, speed_m_s)
            cars.append(cache[mass])
        offsets = car_axle_offsets_m(train)
        car_starts = 2 * train.half_car_length_m * np.arange(train.n_cars)
        positions = (car_starts[:, None] + offsets[None, :]).ravel()
        return cls(tuple(cars), positions - positions[0])

    @property
    def n_cars(self) -> int:
        """Number of cars."""
        return len(self.cars)

    @property
    def static_wheel_loads_n(self) -> np.ndarray:
        """Static wheel load P0 of every wheelset's wheels [N], (4 * n_cars,)."""
        return np.repeat([car.static_wheel_load_n for car in self.cars], WHEELSETS_PER_CAR)

    @property
    def car_front_offsets_m(self) -> np.ndarray:
        """Offset of each car's first wheelset behind the train's first wheelset [m]."""
        return self.wheelset_offsets_m[::WHEELSETS_PER_CAR]

    @property
    def car_wheelbase_span_m(self) -> float:
        """Distance from a car's first to its last wheelset [m]."""
        return float(self.wheelset_offsets_m[WHEELSETS_PER_CAR - 1] - self.wheelset_offsets_m[0])
