"""Campaigns with the real passage: reproducible, parallel, resumable, failure-tolerant."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from simcore.cli import main as simcore_main
from simcore.cli_pipeline import main as cli_main
from simcore.montecarlo import CampaignMismatchError, PlanSpec, read_dataset, run_campaign
from simcore.montecarlo.dataset import DatasetWriter, completed_ids

REPO = Path(__file__).resolve().parents[2]


def test_same_seed_same_dataset_serial_and_parallel(tmp_path, cheap_base) -> None:
    spec = PlanSpec("table3", 8, seed=11)
    serial = run_campaign(spec, cheap_base, tmp_path / "a.csv", workers=1, progress_bar=False)
    parallel = run_campaign(spec, cheap_base, tmp_path / "b.csv", workers=2, progress_bar=False)
    assert serial.complete and parallel.complete, "both campaigns must complete"
    assert serial.sha256 == parallel.sha256, "same seed must give a byte-identical dataset"
    data = read_dataset(tmp_path / "a.csv")
    assert data.ok.all(), f"all samples must succeed: {data.data['error']}"
    assert np.all(data.data["max_midspan_displacement_m"] > 1e-4), "real displacements (m)"
    meta = json.loads((tmp_path / "a.json").read_text())
    for key in ("plan", "seed", "simcore_version", "git_revision", "config_hash", "sha256"):
        assert meta.get(key) is not None, f"sidecar must record {key}"
    assert meta["sha256"] == serial.sha256, "sidecar sha256 is the data's"


def test_failed_samples_are_recorded_and_do_not_stop(tmp_path, cheap_base) -> None:
    # damping_ratio must be < 0.2: about half of this envelope fails config validation
    envelope = {
        "elastic_modulus_pa": (2.7e10, 4.2e10),
        "damping_ratio": (0.1, 0.3),
        "carbody_mass_kg": (38000.0, 50000.0),
        "speed_kmh": (200.0, 380.0),
    }
    spec = PlanSpec("envelope", 8, seed=0, envelope=envelope)
    result = run_campaign(spec, cheap_base, tmp_path / "f.csv", workers=1, progress_bar=False)
    data = read_dataset(tmp_path / "f.csv")
    failed = ~data.ok
    assert result.complete and 0 < result.n_failed < 8, f"some fail, got {result.n_failed}"
    assert np.all(data.data["damping_ratio"][failed] >= 0.2), "exactly the invalid ones fail"
    assert all("damping_ratio" in e for e in data.data["error"][failed]), "error names the key"
    assert np.all(np.isnan(data.data["max_midspan_displacement_m"][failed])), "no outputs"


def test_rerun_resumes_and_refuses_other_campaign(tmp_path, cheap_base) -> None:
    path = tmp_path / "r.csv"
    full = run_campaign(PlanSpec("table3", 6, 2), cheap_base, path, workers=1, progress_bar=False)
    again = run_campaign(PlanSpec("table3", 6, 2), cheap_base, path, workers=1, progress_bar=False)
    assert again.n_evaluated == 0 and again.sha256 == full.sha256, "complete: nothing to redo"
    with pytest.raises(CampaignMismatchError, match="another campaign"):
        run_campaign(PlanSpec("table3", 6, 3), cheap_base, path, workers=1, progress_bar=False)


def test_torn_last_line_is_dropped(tmp_path) -> None:
    path = tmp_path / "t.csv"
    with DatasetWriter(path) as writer:
        writer.write({"sample_id": 0, "status": "ok", "max_midspan_displacement_m": 1e-3})
    with open(path, "a") as handle:
        handle.write("1,ok,3.4")  # killed mid-write
    assert completed_ids(path) == {0}, "the torn row must not count as done"
    assert path.read_text().endswith("\n"), "the torn row is cut off"


def _lines(path: Path) -> int:
    return path.read_bytes().count(b"\n") if path.exists() else 0


def test_killed_and_resumed_equals_uninterrupted(tmp_path, cheap_base, capsys) -> None:
    """``generate`` killed with SIGKILL (a real process), then rerun: the resume (the CLI's
    ``main`` in this process) adds only the missing rows, byte for byte the whole campaign."""
    config = tmp_path / "base.json"
    config.write_text(json.dumps({**cheap_base, "solver": {"dt_s": 1e-3, "n_modes": 4}}))
    args = ["--plan", "table3", "--n-samples", "40", "--seed", "5", "--config", str(config)]
    killed = tmp_path / "killed.csv"
    command = [sys.executable, "-m", "simcore.cli_pipeline", "generate", *args, "--no-progress"]
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    proc = subprocess.Popen(
        [*command, "--out", str(killed), "--workers", "2"],
        cwd=REPO,
        env=env,
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and _lines(killed) < 6:  # header + 5 rows, read-only
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    n_before = len(completed_ids(killed))
    assert 5 <= n_before < 40, f"the kill must land mid-campaign, {n_before} rows were done"
    status = cli_main(["generate", *args, "--no-progress", "--out", str(killed),
                       "--workers", "2"])
    out, err = capsys.readouterr()
    assert status == 0, err
    summary = json.loads(out)
    assert summary["n_evaluated"] == 40 - n_before, "the rerun completes only missing samples"
    whole = run_campaign(
        PlanSpec("table3", 40, 5),
        json.loads(config.read_text()),
        tmp_path / "whole.csv",
        workers=1,
        progress_bar=False,
    )
    assert summary["sha256"] == whole.sha256, "killed + resumed must equal uninterrupted"


def test_dask_local_cluster_gives_the_same_dataset(tmp_path, cheap_base) -> None:
    distributed = pytest.importorskip("distributed")
    spec = PlanSpec("table3", 4, seed=9)
    local = run_campaign(spec, cheap_base, tmp_path / "l.csv", workers=1, progress_bar=False)
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None
    ) as cluster:
        remote = run_campaign(
            spec,
            cheap_base,
            tmp_path / "d.csv",
            scheduler=cluster.scheduler_address,
            progress_bar=False,
        )
    assert remote.sha256 == local.sha256, "Dask and local runs must give the same dataset"


def test_cli_generate_bad_envelope_is_one_line_exit_2(tmp_path, capsys) -> None:
    """Through ``simcore.cli.main`` in this process (an input error needs no subprocess)."""
    status = simcore_main(["generate", "--plan", "envelope", "--n-samples", "3",
                           "--out", str(tmp_path / "x.csv"), "--envelope", "speed_kmh=fast"])
    assert status == 2, "a user error exits with status 2"
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "NAME=MIN:MAX" in err, err


def test_lift_off_is_flagged_counted_and_kept_for_training(tmp_path) -> None:
    # German high irregularities: at 420 km/h the unsprung-mass inertia lifts a wheel whatever
    # the irregularity seed (raw dP/P near 2); at 100 km/h it is 16 times smaller.
    base = {"train": {"n_cars": 1, "approach_length_m": 60.0},
            "irregularity": {"spectrum": "german_high"}, "solver": {"dt_s": 1e-3}}
    bridge = {"elastic_modulus_pa": 3.45e10, "damping_ratio": 0.02, "carbody_mass_kg": 40000.0}
    spec = PlanSpec("points", 2, seed=0,
                    points=({**bridge, "speed_kmh": 420.0}, {**bridge, "speed_kmh": 100.0}))
    result = run_campaign(spec, base, tmp_path / "l.csv", workers=1, progress_bar=False)
    data = read_dataset(tmp_path / "l.csv")
    fast = data.data["speed_kmh"] == 420.0
    assert data.ok.all(), f"lift-off samples stay ok (trainable): {data.data['status']}"
    assert data.data["wheel_lift_off"][fast].tolist() == [1.0], "420 km/h lifts a wheel"
    assert data.data["wheel_lift_off"][~fast].tolist() == [0.0], "100 km/h keeps contact"
    assert data.data["min_wheel_load_n"][fast][0] < 0 < data.data["min_wheel_load_n"][~fast][0], (
        f"min wheel loads {data.data['min_wheel_load_n']}")
    assert result.n_lift_off == 1 and result.to_dict()["n_lift_off"] == 1, "campaign count"
    meta = json.loads((tmp_path / "l.json").read_text())
    assert meta["n_lift_off"] == 1 and meta["n_ok"] == 2, f"sidecar counts: {meta}"
    assert meta["units"]["min_wheel_load_n"] == "N", "unit of the new column"
    assert data.matrix(["max_wheel_unloading_rate"]).shape == (2, 1), "both rows trainable"


def test_moving_force_campaign_counts_no_lift_off(tmp_path, cheap_base) -> None:
    result = run_campaign(PlanSpec("table3", 2, seed=1), cheap_base, tmp_path / "m.csv",
                          workers=1, progress_bar=False)
    data = read_dataset(tmp_path / "m.csv")
    assert result.n_lift_off == 0, "constant axle loads cannot lift off"
    assert np.all(np.isnan(data.data["wheel_lift_off"])), "no wheel loads: flag left empty"
