"""The committed monitoring streams against the shipped surrogate (groundwork for issue 10).

``models/paper-23m/streams/*.jsonl`` are car31 passages with 2 % sensor noise
(``python -m simcore stream``). Standardised by the surrogate's predictive distribution at the
bridge's inspected state plus the sensor noise,
:math:`z = (\\ln y_m - \\mu) / \\sqrt{\\sigma^2 + r^2 + (a / y_m)^2}`, the healthy stream must
be centred with at most unit spread, and the damaged ones (E = 0.9 and 0.85 x nominal) shifted
up: a softer girder deflects more.
"""

from __future__ import annotations

import hashlib
import json
import math

import numpy as np

from app.surrogate import Surrogate
from tests.app.conftest import SHIPPED_MODELS

STREAMS = SHIPPED_MODELS / "paper-23m" / "streams"
MODEL = Surrogate(SHIPPED_MODELS / "paper-23m" / "1")
DISPLACEMENT = "max_midspan_displacement_m"


def _z(name: str) -> np.ndarray:
    path = STREAMS / name
    meta = json.loads(path.with_suffix(".json").read_text())
    assert hashlib.sha256(path.read_bytes()).hexdigest() == meta["sha256"]
    passages = [json.loads(line) for line in path.read_text().splitlines()]
    assert len(passages) >= 200
    state = {"elastic_modulus_pa": meta["nominal_elastic_modulus_pa"],
             "damping_ratio": meta["damping_ratio"]}
    x = np.array([[{**state, **p}[f.name] for f in MODEL.features] for p in passages])
    pred = MODEL.predict(x)
    col = MODEL.outputs.index(DISPLACEMENT)
    noise = meta["sensor_noise"][DISPLACEMENT]
    measured = np.array([p["measured"][DISPLACEMENT] for p in passages])
    spread = np.sqrt(pred.log_scale[:, col] ** 2 + noise["relative"] ** 2
                     + (noise["absolute"] / measured) ** 2)
    return (np.log(measured) - pred.log_location[:, col]) / spread


def test_the_healthy_stream_is_centred_and_not_under_covered_by_the_model() -> None:
    z = _z("healthy-n200-seed401.jsonl")
    # 200 draws: mean within 3/sqrt(200) = 0.21 of 0
    assert abs(z.mean()) < 3 / math.sqrt(len(z))
    # std 0.56 here: the predictive sigma holds sigma_e = 0.028, the surrogate's held-out error
    # over the whole envelope, and at the nominal state the surrogate is closer than that; the
    # spread is conservative, never narrower than the passages'. A drift test on z must be
    # calibrated for it (issue 10)
    assert 0.3 < z.std() < 1.15


def test_the_damaged_streams_are_shifted_by_the_loss_of_stiffness() -> None:
    healthy = _z("healthy-n200-seed401.jsonl").mean()
    e090 = _z("e090-n200-seed402.jsonl").mean()
    e085 = _z("e085-n200-seed403.jsonl").mean()
    # static deflection ~ 1/E: ln(1/0.9) = 0.105 and ln(1/0.85) = 0.163 in the log, over a
    # predictive spread of about 0.03 (z means 4.2 and 6.4 here)
    assert healthy + 2.0 < e090 < e085
