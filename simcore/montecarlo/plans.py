"""Sampling plans: the paper's Table 3, a space-filling operating envelope, a scatter plan and a
list of check points (each repeated over irregularity seeds).

Every sample ``i`` of a campaign with seed ``s`` owns the numpy seed sequence
``SeedSequence(s, spawn_key=(i,))`` (what ``SeedSequence(s).spawn(n)[i]`` gives): its random
parameters (Table 3) and its irregularity seed come from it, so sample ``i`` does not depend on
``n`` or on the order of evaluation, and a rerun reproduces it exactly.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from typing import Any, Literal

import numpy as np
from scipy.stats import qmc

from simcore.montecarlo.schema import PARAMETER_COLUMNS

Plan = Literal["table3", "envelope", "scatter", "points"]
Design = Literal["lhs", "sobol"]
PLANS: tuple[str, ...] = ("table3", "envelope", "scatter", "points")

#: Paper Table 3: (mean, std) of the normal variables and (min, max) of the car-body mass.
TABLE3: dict[str, tuple[str, float, float]] = {
    "elastic_modulus_pa": ("normal", 3.45e10, 2.76e9),
    "damping_ratio": ("normal_positive", 0.02, 0.003),
    "carbody_mass_kg": ("uniform", 40000.0, 48000.0),
    "speed_kmh": ("normal", 300.0, 5.0),
}
#: Default operating envelope [min, max] per variable, for online use.
DEFAULT_ENVELOPE: dict[str, tuple[float, float]] = {
    "elastic_modulus_pa": (2.7e10, 4.2e10),
    "damping_ratio": (0.01, 0.035),
    "carbody_mass_kg": (38000.0, 50000.0),
    "speed_kmh": (200.0, 380.0),
}
#: Fixed parameters of the scatter plan: the Table 3 means.
DEFAULT_POINT: dict[str, float] = {
    "elastic_modulus_pa": 3.45e10,
    "damping_ratio": 0.02,
    "carbody_mass_kg": 44000.0,
    "speed_kmh": 300.0,
}


@dataclass(frozen=True)
class Sample:
    """The random inputs of one passage (SI units as in the names; speed in km/h)."""

    sample_id: int
    elastic_modulus_pa: float
    damping_ratio: float
    carbody_mass_kg: float
    speed_kmh: float
    irregularity_seed: int


@dataclass(frozen=True)
class PlanSpec:
    """Which samples a campaign evaluates.

    Attributes
    ----------
    plan : {"table3", "envelope", "scatter", "points"}
        Table 3 distributions; a Latin hypercube / Sobol design over ``envelope``; ``point``
        fixed with only the irregularity seed varying (irreducible scatter); or every entry of
        ``points`` repeated over ``n_samples / len(points)`` irregularity seeds.
    n_samples : int
        Number of samples (a multiple of ``len(points)`` for the points plan).
    seed : int
        Campaign seed (non-negative).
    design : {"lhs", "sobol"}
        Space-filling design of the envelope plan: Latin hypercube, or the first ``n_samples``
        points of a scrambled Sobol sequence of the next power-of-two length.
    envelope : dict of str to (float, float)
        [min, max] per parameter for the envelope plan.
    point : dict of str to float
        Fixed parameters of the scatter plan.
    points : tuple of dict of str to float
        Parameter sets of the points plan; sample ``i`` uses ``points[i // n_seeds]``.
    table3_means : dict of str to float
        Means replacing those of :data:`TABLE3` for the normal variables (e.g. a bridge's
        inspected E and damping); the standard deviations stay.
    """

    plan: Plan
    n_samples: int
    seed: int = 0
    design: Design = "lhs"
    envelope: Mapping[str, tuple[float, float]] = field(
        default_factory=lambda: dict(DEFAULT_ENVELOPE)
    )
    point: Mapping[str, float] = field(default_factory=lambda: dict(DEFAULT_POINT))
    points: tuple[Mapping[str, float], ...] = ()
    table3_means: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.plan not in PLANS:
            raise ValueError(f"plan must be one of {', '.join(PLANS)}, not {self.plan!r}")
        if self.design not in ("lhs", "sobol"):
            raise ValueError(f"design must be lhs or sobol, not {self.design!r}")
        if self.n_samples < 1 or self.seed < 0:
            raise ValueError("n_samples must be >= 1 and seed >= 0")
        for name in PARAMETER_COLUMNS:
            low, high = self.envelope[name]
            if not low < high:
                raise ValueError(f"envelope {name}: min {low} must be below max {high}")
        for name, mean in self.table3_means.items():
            if name not in TABLE3 or TABLE3[name][0] == "uniform" or not mean > 0:
                raise ValueError(f"table3_means: {name}={mean} is not a positive normal mean")
        if self.plan == "points":
            if not self.points or self.n_samples % len(self.points):
                raise ValueError("the points plan needs points and n_samples a multiple of them")
            for k, values in enumerate(self.points):
                missing = [name for name in PARAMETER_COLUMNS if name not in values]
                if missing or not all(float(values[n]) > 0 for n in PARAMETER_COLUMNS):
                    raise ValueError(
                        f"points[{k}] needs positive {', '.join(PARAMETER_COLUMNS)}"
                    )

    @property
    def seeds_per_point(self) -> int:
        """Irregularity seeds of each entry of ``points`` (points plan)."""
        return self.n_samples // max(1, len(self.points))

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready description (recorded in the dataset sidecar)."""
        data = asdict(self)
        data["envelope"] = {k: list(v) for k, v in self.envelope.items()}
        data["point"] = dict(self.point)
        data["points"] = [dict(p) for p in self.points]
        if self.table3_means:  # only when set: older campaigns keep their hash
            data["table3_means"] = dict(self.table3_means)
        else:
            del data["table3_means"]
        if self.plan == "table3":
            data["distributions"] = {k: list(v) for k, v in self.distributions().items()}
        return data


    def distributions(self) -> dict[str, tuple[str, float, float]]:
        """Table 3 with :attr:`table3_means` applied."""
        return {
            name: (kind, float(self.table3_means.get(name, a)), b)
            for name, (kind, a, b) in TABLE3.items()
        }


def _sample_sequence(seed: int, sample_id: int) -> tuple[np.random.Generator, int]:
    """Parameter generator and irregularity seed of one sample."""
    parameters, irregularity = np.random.SeedSequence(seed, spawn_key=(sample_id,)).spawn(2)
    return np.random.default_rng(parameters), int(irregularity.generate_state(1, np.uint32)[0])


def _table3_draw(rng: np.random.Generator,
                 distributions: Mapping[str, tuple[str, float, float]]) -> dict[str, float]:
    values = {}
    for name, (kind, a, b) in distributions.items():
        if kind == "uniform":
            values[name] = float(rng.uniform(a, b))
        else:
            value = float(rng.normal(a, b))
            while kind == "normal_positive" and value <= 0.0:
                value = float(rng.normal(a, b))
            values[name] = value
    return values


def make_samples(spec: PlanSpec) -> list[Sample]:
    """All samples of ``spec``, ordered by ``sample_id`` (0 .. n_samples - 1)."""
    design_points = None
    if spec.plan == "envelope":
        root = np.random.default_rng(np.random.SeedSequence(spec.seed))
        d = len(PARAMETER_COLUMNS)
        if spec.design == "sobol":
            exponent = int(np.ceil(np.log2(spec.n_samples)))
            unit = qmc.Sobol(d, scramble=True, rng=root).random_base2(exponent)[: spec.n_samples]
        else:
            unit = qmc.LatinHypercube(d, rng=root).random(spec.n_samples)
        lows = [spec.envelope[name][0] for name in PARAMETER_COLUMNS]
        highs = [spec.envelope[name][1] for name in PARAMETER_COLUMNS]
        design_points = qmc.scale(unit, lows, highs)
    samples = []
    for i in range(spec.n_samples):
        rng, irregularity_seed = _sample_sequence(spec.seed, i)
        if spec.plan == "table3":
            values = _table3_draw(rng, spec.distributions())
        elif design_points is not None:
            values = dict(zip(PARAMETER_COLUMNS, map(float, design_points[i]), strict=True))
        elif spec.plan == "points":
            chosen = spec.points[i // spec.seeds_per_point]
            values = {name: float(chosen[name]) for name in PARAMETER_COLUMNS}
        else:
            values = {name: float(spec.point[name]) for name in PARAMETER_COLUMNS}
        samples.append(Sample(sample_id=i, irregularity_seed=irregularity_seed, **values))
    return samples
