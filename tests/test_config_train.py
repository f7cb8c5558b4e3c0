"""``train`` is a union of the train models, discriminated by ``model`` (car31 when omitted):
each model has its own keys, a key of another model is refused with a message naming it."""

import pytest

from simcore.config import (
    TRAIN_MODELS,
    Car31Train,
    ConfigError,
    MovingForceTrain,
    PassageConfig,
    SprungMassTrain,
    validate_config,
)
from simcore.passage import run_passage


def test_model_chooses_the_config_class():
    assert type(PassageConfig().train) is Car31Train
    assert type(validate_config({"train": {"n_cars": 2}}).train) is Car31Train
    sprung = validate_config({"train": {"model": "sprung_mass", "mass_kg": 6000.0}}).train
    assert type(sprung) is SprungMassTrain and sprung.mass_kg == 6000.0
    moving = validate_config({"train": {"model": "moving_force", "axle_positions_m": [0.0, 2.5],
                                        "axle_loads_n": [1e5, 1e5]}}).train
    assert type(moving) is MovingForceTrain and moving.axle_loads_n == (1e5, 1e5)


@pytest.mark.parametrize("model", list(TRAIN_MODELS))
def test_each_model_dumps_its_own_keys_and_round_trips(model):
    config = validate_config({"train": {"model": model, "n_cars": 3}})
    dumped = config.model_dump(mode="json")
    assert set(dumped["train"]) == set(TRAIN_MODELS[model].model_fields)
    assert validate_config(dumped) == config


@pytest.mark.parametrize("train,words", [
    ({"mass_kg": 5000.0}, ["train.mass_kg = 5000.0", "not a key of train.model = 'car31'",
                           "a key of 'sprung_mass'"]),
    ({"model": "sprung_mass", "axle_loads_n": [1.0]},
     ["train.axle_loads_n", "not a key of train.model = 'sprung_mass'", "'moving_force'"]),
    ({"model": "tram"}, ["train.model = 'tram'", "'car31', 'sprung_mass', 'moving_force'"]),
    ({"model": "sprung_mass", "stiffness_n_m": 0.0}, ["train.stiffness_n_m = 0.0", "must be > 0"]),
    ({"model": "moving_force", "n_cars": 21}, ["train.n_cars = 21", "must be >= 1 and <= 20"]),
    ({"model": "moving_force", "axle_loads_n": [1e5]}, ["given together"]),
])
def test_bad_train_names_the_key_and_what_is_allowed(train, words):
    with pytest.raises(ConfigError) as err:
        validate_config({"train": train})
    for word in words:
        assert word in str(err.value), f"{word!r} in {err.value}"


def test_sprung_mass_keys_reach_the_solver():
    # a static check: the mass crossing at 5 km/h deflects the mid-span by about
    # P L^3 / (48 EI) (the closed form, within 1 %): the configured mass_kg is the one used
    config = validate_config({"speed_kmh": 5.0, "irregularity": {"spectrum": "none"},
                              "solver": {"method": "coupled"},
                              "train": {"model": "sprung_mass", "mass_kg": 20000.0}})
    bridge = config.bridge
    expected = 20000.0 * 9.81 * bridge.span_m ** 3 / (
        48 * bridge.elastic_modulus_pa * bridge.inertia_vertical_m4)
    found = run_passage(config).summary()["max_midspan_displacement_m"]
    assert found == pytest.approx(expected, rel=0.01), f"{found:.6g} m vs {expected:.6g} m"


def test_training_names_a_sidecar_key_of_another_train_model(tmp_path):
    # a campaign sidecar written before the union (car31 with the sprung mass's keys)
    import json
    import shutil
    from pathlib import Path

    from simcore.surrogate.training import train_surrogate

    data = Path(__file__).resolve().parents[1] / "models" / "paper-23m" / "datasets"
    csv = shutil.copy(data / "table3-n100-seed101.csv", tmp_path)
    meta = json.loads((data / "table3-n100-seed101.json").read_text())
    meta["base_config"]["train"]["mass_kg"] = 5750.0
    (tmp_path / "table3-n100-seed101.json").write_text(json.dumps(meta))
    with pytest.raises(ValueError, match=r"base_config: invalid config: train.mass_kg = 5750.0: "
                                         r"not a key of train.model = 'car31'"):
        train_surrogate(Path(csv))


def test_the_vocabulary_names_every_train_model():
    import typing

    from simcore.vocabulary import TrainModel

    assert list(TRAIN_MODELS) == list(typing.get_args(TrainModel)), "one name list for both"
