"""Files of a :class:`~simcore.result.PassageResult`: its histories as ``.npz``, its mid-span
displacement as a PNG."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from simcore.result import PassageResult


def save_histories(result: PassageResult, path: str | Path) -> Path:
    """Write :meth:`PassageResult.histories` to a compressed ``.npz`` file; returns the path."""
    target = Path(path)
    arrays: dict[str, Any] = dict(result.histories())
    np.savez_compressed(target, **arrays)
    return target


def plot_displacement(result: PassageResult, path: str | Path) -> Path:
    """Mid-span vertical displacement history [mm] to a PNG (every iteration's run, if any);
    returns the path.

    Like paper Fig. 3, the iterative solver's successive bridge runs are drawn one above
    the other, the final one in bold.
    """
    from matplotlib.figure import Figure  # object API: no global backend switch

    fig = Figure(figsize=(8, 4))
    ax = fig.subplots()
    runs = result.iteration_midspan_displacement_m
    for i, run in enumerate(runs[:-1] if runs else ()):
        ax.plot(result.time_s, 1e3 * run, lw=0.8, alpha=0.7, label=f"run {i + 1}")
    label = f"run {len(runs)} (final)" if runs else "mid-span, girder axis"
    obs = result.observations
    if obs is not None and len(obs.names) > 1:
        label += f", span {obs.spans[obs.governing()['displacement_m']]}"
    ax.plot(result.time_s, 1e3 * result.midspan_displacement_m, lw=1.6, color="k", label=label)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("mid-span vertical displacement [mm] (downward +)")
    ax.set_title(f"{result.config.train.model}, {result.config.speed_kmh:g} km/h")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    target = Path(path)
    fig.savefig(target, dpi=120)
    return target
