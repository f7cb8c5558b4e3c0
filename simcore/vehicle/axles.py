r"""Axle layout and static axle loads of the simple train models (paper Table 1).

A car of length :math:`2 d_3` carries two bogies at :math:`\pm d_2` from its centre, each with
two wheelsets at :math:`\pm d_1` from the bogie centre. Positions are distances behind the
first axle [m]; the first axle of car 0 is :math:`d_3 - d_2 - d_1` behind the car's front.
The static axle load shares the car's weight equally over its four axles,

.. math:: P = \frac{(M_c + 2 M_b + 4 M_w)\, g}{4}.
"""

from __future__ import annotations

import numpy as np

from simcore.config import MovingForceTrain, TrainBase
from simcore.constants import G


def car_axle_offsets_m(train: TrainBase) -> np.ndarray:
    """Axle positions of one car behind its own front coupler [m], front to rear (4,)."""
    d1, d2, d3 = train.half_wheelbase_m, train.half_bogie_distance_m, train.half_car_length_m
    return d3 + np.array([-d2 - d1, -d2 + d1, d2 - d1, d2 + d1])


def static_axle_loads_n(train: TrainBase) -> np.ndarray:
    """Static load of every axle of the train [N], ``(4 * n_cars,)``, front to rear."""
    car = np.asarray(train.carbody_masses_kg())
    per_axle = (car + 2 * train.bogie_mass_kg + 4 * train.wheelset_mass_kg) * G / 4.0
    return np.repeat(per_axle, 4)


def axle_layout(train: TrainBase) -> tuple[np.ndarray, np.ndarray]:
    """(positions behind the first axle [m], static loads [N]) of every axle.

    Explicit ``axle_positions_m`` / ``axle_loads_n`` of a ``moving_force`` config take
    precedence over the car geometry.
    """
    if (isinstance(train, MovingForceTrain) and train.axle_positions_m is not None
            and train.axle_loads_n is not None):
        return np.asarray(train.axle_positions_m, float), np.asarray(train.axle_loads_n, float)
    offsets = car_axle_offsets_m(train)
    cars = 2 * train.half_car_length_m * np.arange(train.n_cars)
    positions = (cars[:, None] + offsets[None, :]).ravel()
    return positions - positions[0], static_axle_loads_n(train)
