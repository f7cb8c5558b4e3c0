"""A campaign over a continuous girder: the base config's spans reach every sample."""

import numpy as np

from simcore.montecarlo import PlanSpec, read_dataset, run_campaign


def test_campaign_on_a_two_span_girder(tmp_path, cheap_base) -> None:
    base = {**cheap_base, "bridge": {"spans_m": [20.0, 26.0]}}
    run_campaign(PlanSpec("table3", 2, seed=3), base, tmp_path / "c.csv", workers=1,
                 progress_bar=False)
    data = read_dataset(tmp_path / "c.csv")
    assert data.ok.all(), f"all samples must succeed: {data.data['error']}"
    assert data.meta["base_config"]["bridge"]["spans_m"] == [20.0, 26.0]
    assert np.all(data.data["max_midspan_displacement_m"] > 1e-4)
    assert set(np.unique(data.data["governing_span_displacement"])) <= {1.0, 2.0}
    per_span = np.maximum(data.data["max_midspan_displacement_span_1_m"],
                          data.data["max_midspan_displacement_span_2_m"])
    np.testing.assert_array_equal(per_span, data.data["max_midspan_displacement_m"])
