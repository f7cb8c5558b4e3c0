"""Progress of a campaign run without a tqdm bar (how the retrain worker runs it)."""

from pathlib import Path

import pytest

from simcore.montecarlo.campaign import run_campaign
from simcore.montecarlo.plans import PlanSpec


@pytest.mark.parametrize("workers", [1, 2])
def test_progress_advances_without_a_bar(tmp_path: Path, cheap_base: dict, workers: int) -> None:
    """A disabled tqdm bar never advances its ``n``; the reported fraction must, one step per
    finished sample."""
    fractions: list[float] = []
    run_campaign(PlanSpec("table3", 4, 5), cheap_base, tmp_path / "p.csv", workers=workers,
                 progress_bar=False, progress=lambda fraction, message: fractions.append(fraction))
    assert fractions == [0.25, 0.5, 0.75, 1.0]
