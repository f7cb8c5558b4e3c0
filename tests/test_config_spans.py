"""``bridge.span_m`` / ``bridge.spans_m``: one span as today, 2 or 3 spans, clear errors."""

import json

import pytest

from simcore.config import BridgeConfig, ConfigError, PassageConfig, validate_config


def test_one_span_in_spans_m_is_todays_span_m():
    # the same config, the same dump (and so the same campaign hash) as span_m alone
    for data in ({"spans_m": [23.1]}, {"span_m": 23.1, "spans_m": [23.1]}, {}):
        cfg = validate_config({"bridge": data})
        assert cfg == PassageConfig()
        assert cfg.bridge.span_lengths_m == (23.1,) and cfg.bridge.total_length_m == 23.1
        assert cfg.model_dump(mode="json") == PassageConfig().model_dump(mode="json")
        assert "spans_m" not in cfg.model_dump(mode="json")["bridge"]


@pytest.mark.parametrize("spans", [[20.0, 25.0], [23.1, 23.1, 23.1]])
def test_continuous_girder_round_trips(spans):
    cfg = validate_config({"bridge": {"spans_m": spans}})
    assert cfg.bridge.span_m is None and cfg.bridge.spans_m == tuple(spans)
    assert cfg.bridge.total_length_m == pytest.approx(sum(spans), rel=1e-15)
    dumped = json.loads(json.dumps(cfg.model_dump(mode="json")))
    assert dumped["bridge"]["span_m"] is None and dumped["bridge"]["spans_m"] == spans
    assert PassageConfig.model_validate(dumped) == cfg, "the dump validates to the same config"


@pytest.mark.parametrize("bridge,words", [
    ({"spans_m": [20.0, 25.0], "span_m": 20.0}, ("span_m", "single span", "spans_m")),
    ({"spans_m": [20.0], "span_m": 21.0}, ("span_m = 21.0", "spans_m = [20.0]", "disagree")),
    ({"spans_m": [20.0, 0.0]}, ("bridge.spans_m", "> 0 and <= 200")),
    ({"spans_m": [20.0, 250.0]}, ("bridge.spans_m", "> 0 and <= 200")),
    ({"spans_m": [20.0] * 4}, ("bridge.spans_m", "at most 3")),
    ({"spans_m": []}, ("bridge.spans_m", "at least 1")),
    ({"span_m": None}, ("span_m", "spans_m")),
])
def test_bad_spans_name_the_key_and_the_range(bridge, words):
    with pytest.raises(ConfigError) as err:
        validate_config({"bridge": bridge})
    for word in words:
        assert word in str(err.value), f"{word!r} in {err.value}"


def test_n_elements_counts_per_span():
    from simcore.bridge import BridgeModel

    model = BridgeModel(BridgeConfig(spans_m=(20.0, 25.0, 20.0), n_elements=10))
    assert model.n_elements == 30
    assert [s.x_m for s in model.supports] == [0.0, 20.0, 45.0, 65.0]
    assert [model.node_x_m[s.node] for s in model.supports] == [0.0, 20.0, 45.0, 65.0]
    assert [p.x_m for p in model.observation_points] == [10.0, 32.5, 55.0]


def test_shipped_datasets_keep_their_config_hash():
    # the base config of every shipped campaign resolves to the same dump and hash as when run
    from pathlib import Path

    from simcore.montecarlo.campaign import _canonical_hash

    sidecars = sorted((Path(__file__).resolve().parents[1] / "models").glob(
        "*/datasets/*-seed*.json"))
    assert sidecars
    for path in sidecars:
        meta = json.loads(path.read_text())
        resolved = PassageConfig.model_validate(meta["base_config"]).model_dump(mode="json")
        assert resolved == meta["base_config"], path.name
        assert _canonical_hash(resolved) == meta["config_hash"], path.name
