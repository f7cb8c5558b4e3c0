"""Synthetic monitoring streams: passage requests with measured responses from car31 runs.

``python -m simcore stream CONFIG.json --n N --seed S --e-factor F --out F.jsonl`` simulates N
passages over a bridge whose E is ``F`` times the config's (damping as in the config), each
with the traffic of the paper's Table 3 (speed ~ N(300, 5) km/h, car-body mass ~ U(40, 48) t)
and its own irregularity seed, through the ordinary campaign runner (points plan, dataset
``<out>.sims.csv`` with its sidecar). Each JSONL line is one passage request for the service:
``bridge_id``, ``passed_at`` (every :data:`PASSAGE_INTERVAL_S` from :data:`STREAM_START`),
``speed_kmh``, ``carbody_mass_kg``, ``client_passage_id`` and ``measured``: the simulated
bridge responses plus Gaussian sensor noise of standard deviation
:math:`\\sqrt{a^2 + (r y)^2}` (:data:`DEFAULT_SENSOR_NOISE`, absolute ``a`` and relative ``r``).
``<out>.json`` records the seeds, the true E, the noise model and the dataset's sha256.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from datetime import UTC, datetime, timedelta
from pathlib import Path
from typing import Any

import numpy as np

from simcore.montecarlo.campaign import run_campaign
from simcore.montecarlo.dataset import read_dataset
from simcore.montecarlo.plans import TABLE3, PlanSpec

#: Sensor noise per measured output: (absolute std in the output's unit, relative std, 1).
#: 2 % of the reading plus a floor: 0.01 mm for a displacement transducer, 0.01 m/s^2 for an
#: accelerometer.
DEFAULT_SENSOR_NOISE: dict[str, tuple[float, float]] = {
    "max_midspan_displacement_m": (1e-5, 0.02),
    "max_deck_acceleration_m_s2": (0.01, 0.02),
}
STREAM_START = datetime(2026, 1, 1, tzinfo=UTC)
PASSAGE_INTERVAL_S = 600.0
#: Spawn keys of the stream's generators (traffic, sensor noise), after the seed.
_TRAFFIC, _NOISE = 0, 1


def traffic_points(n: int, seed: int, elastic_modulus_pa: float,
                   damping_ratio: float) -> list[dict[str, float]]:
    """``n`` passages of the paper's traffic over a bridge with the given E and damping."""
    rng = np.random.default_rng([seed, _TRAFFIC])
    _, v_mean, v_std = TABLE3["speed_kmh"]
    _, m_low, m_high = TABLE3["carbody_mass_kg"]
    speeds = rng.normal(v_mean, v_std, n)
    masses = rng.uniform(m_low, m_high, n)
    return [{"elastic_modulus_pa": elastic_modulus_pa, "damping_ratio": damping_ratio,
             "carbody_mass_kg": float(m), "speed_kmh": float(v)}
            for v, m in zip(speeds, masses, strict=True)]


def measured_passages(
    sims: Path, bridge_id: str, seed: int,
    noise: Mapping[str, tuple[float, float]] = DEFAULT_SENSOR_NOISE,
) -> list[dict[str, Any]]:
    """The passage requests of a simulated stream, sensor noise added (failed runs skipped)."""
    dataset = read_dataset(sims)
    rng = np.random.default_rng([seed, _NOISE])
    ok = dataset.ok
    ids = dataset.data["sample_id"][ok].astype(int)
    true = {name: dataset.data[name][ok].astype(float) for name in noise}
    noisy = {name: values + rng.standard_normal(values.size) * np.hypot(a, r * values)
             for (name, (a, r)), values in zip(noise.items(), true.values(), strict=True)}
    out = []
    for k, sample_id in enumerate(ids):
        out.append({
            "bridge_id": bridge_id,
            "passed_at": (STREAM_START + timedelta(seconds=PASSAGE_INTERVAL_S * int(sample_id))
                          ).isoformat().replace("+00:00", "Z"),
            "speed_kmh": float(dataset.data["speed_kmh"][ok][k]),
            "carbody_mass_kg": float(dataset.data["carbody_mass_kg"][ok][k]),
            "client_passage_id": f"stream-{seed}-{int(sample_id)}",
            "measured": {name: float(noisy[name][k]) for name in noise},
        })
    return out


def write_stream(
    config: Mapping[str, Any], n: int, seed: int, e_factor: float, out: Path,
    bridge_id: str = "paper-23m", workers: int | None = None, progress_bar: bool = True,
) -> dict[str, Any]:
    """Simulate the stream and write ``out`` (JSONL) and ``out.with_suffix('.json')``.

    Raises
    ------
    ValueError
        ``n`` below 1 or ``e_factor`` outside (0, 2].
    """
    if n < 1:
        raise ValueError(f"--n: {n} passages, need at least 1")
    if not 0.0 < e_factor <= 2.0:
        raise ValueError(f"--e-factor: {e_factor} outside (0, 2]")
    bridge = dict(config.get("bridge", {}))
    nominal = float(bridge.get("elastic_modulus_pa", TABLE3["elastic_modulus_pa"][1]))
    damping = float(bridge.get("damping_ratio", TABLE3["damping_ratio"][1]))
    true_e = e_factor * nominal
    points = traffic_points(n, seed, true_e, damping)
    sims = out.with_name(out.stem + ".sims.csv")
    spec = PlanSpec("points", n, seed, points=tuple(points))
    result = run_campaign(spec, config, sims, workers=workers, progress_bar=progress_bar)
    passages = measured_passages(sims, bridge_id, seed)
    out.write_text("".join(json.dumps(p, sort_keys=True) + "\n" for p in passages),
                   encoding="utf-8")
    meta = {
        "bridge_id": bridge_id, "n": n, "n_passages": len(passages), "seed": seed,
        "e_factor": e_factor, "nominal_elastic_modulus_pa": nominal,
        "true_elastic_modulus_pa": true_e, "damping_ratio": damping,
        "traffic": {"speed_kmh": list(TABLE3["speed_kmh"]),
                    "carbody_mass_kg": list(TABLE3["carbody_mass_kg"])},
        "sensor_noise": {k: {"absolute": a, "relative": r}
                         for k, (a, r) in DEFAULT_SENSOR_NOISE.items()},
        "start": STREAM_START.isoformat(), "interval_s": PASSAGE_INTERVAL_S,
        "simulations": {"file": sims.name, "sha256": result.sha256, "n_ok": result.n_ok,
                        "n_failed": result.n_failed},
        "sha256": hashlib.sha256(out.read_bytes()).hexdigest(),
    }
    out.with_suffix(".json").write_text(json.dumps(meta, indent=2) + "\n", encoding="utf-8")
    return meta
