"""A retrain worker target for the dashboard tests (``Settings.retrain_target``): it reports
progress every 0.2 s for up to two minutes and writes nothing, so a test sees a job running
and cancels it (the service kills the worker). No simcore import: it starts fast."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

#: Progress reports, 0.2 s apart.
STEPS = 600


def retrain_paced(bridge_id: str, bridge: dict[str, Any], plan: str, n_samples: int,
                  seed: int, models_dir: Path, version: str,
                  progress: Callable[[float, str], None] | None = None,
                  active_model_dir: Path | None = None) -> Path:
    """Report progress ``i / STEPS`` every 0.2 s; fail if never cancelled."""
    for step in range(STEPS):
        if progress is not None:
            progress(step / STEPS, f"step {step} of {STEPS}")
        time.sleep(0.2)
    raise RuntimeError("the dashboard test did not cancel this job")
