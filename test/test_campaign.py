"""The campaign engine (precland_bringup.campaign): real in-process landings through the serial
path, a 2-worker Dask LocalCluster and a hand-started `dask scheduler` + `dask worker`; resume;
replay of a record; the seed split; and the row statistics against hand-computed values."""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time

import pytest
from precland_bringup.quality import EFFORT_KEYS

from precland_bringup import campaign, stats

# Short landings for the engine's tests: the ideal profile, cut at a few sim seconds (no
# touchdown; the record is what matters: every field must come out the same on every path).
SHORT = campaign.Row(profile="ideal", time_limit_s=4.0)
SEEDS = range(5000, 5003)


def without_wall_time(records):
    return [{k: v for k, v in r.items() if k != "wall_time_s"} for r in records]


@pytest.fixture(scope="module")
def serial_records(tmp_path_factory):
    path = tmp_path_factory.mktemp("serial") / "landings.jsonl"
    result = campaign.run_campaign([SHORT], SEEDS, path, executor="serial", progress=False)
    assert result.flown == len(SEEDS)
    return result.records[SHORT.name]


@pytest.fixture(scope="module")
def landed(tmp_path_factory):
    """One full landing (reality profile, 2 m/s, tuning seed 0): its record in a landings file."""
    path = tmp_path_factory.mktemp("landed") / "landings.jsonl"
    result = campaign.run_campaign([campaign.Row()], range(0, 1), path, executor="serial", progress=False)
    return path, result.records[campaign.Row().name][0]


def test_a_landing_record_holds_scenario_provenance_outcome_and_command_quality(landed):
    _, rec = landed
    assert rec["success"], rec["reason"]
    assert rec["planar_error_m"] < 0.25  # on the 0.95 x 0.75 m platform, with margin
    assert isinstance(rec["rover_turning_at_touchdown"], bool)
    assert rec["seed"] == 0 and rec["scenario"]["seed"] == 0 and rec["scenario"]["profile"] == "reality"
    assert rec["params_hash"] == campaign.params_hash(campaign.Row())
    assert rec["code"] == campaign.code_version() and rec["code"] != ""
    for key in EFFORT_KEYS:
        assert math.isfinite(rec[key]) and rec[key] >= 0.0, key
    assert 0.0 < rec["peak_tilt_deg"] < 60.0
    assert "phases" not in rec


def test_two_worker_local_cluster_gives_the_serial_records(serial_records, tmp_path):
    result = campaign.run_campaign([SHORT], SEEDS, tmp_path / "l.jsonl", executor="dask", workers=2,
                                   progress=False)
    assert result.flown == len(SEEDS) and not result.foreign
    assert without_wall_time(result.records[SHORT.name]) == without_wall_time(serial_records)
    # Every record was appended to the file as it came, in completion order.
    on_file = campaign.read_records(tmp_path / "l.jsonl")
    assert sorted(r["seed"] for r in on_file) == list(SEEDS)


def test_a_hand_started_scheduler_and_worker_give_the_serial_records(serial_records, tmp_path):
    """README's cluster recipe on this machine: `dask scheduler` and `dask worker` started by hand,
    the campaign through --scheduler."""
    sched_file = tmp_path / "scheduler.json"
    common = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    scheduler = subprocess.Popen([sys.executable, "-m", "dask", "scheduler", "--port", "0", "--no-dashboard",
                                  "--scheduler-file", str(sched_file)], **common)
    worker = None
    try:
        deadline = time.monotonic() + 60.0
        while not sched_file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        assert sched_file.exists(), "dask scheduler wrote no scheduler file in 60 s"
        worker = subprocess.Popen([sys.executable, "-m", "dask", "worker", "--scheduler-file",
                                   str(sched_file), "--nthreads", "1", "--nworkers", "1", "--no-dashboard"],
                                  **common)
        address = json.loads(sched_file.read_text())["address"]
        result = campaign.run_campaign([SHORT], SEEDS, tmp_path / "l.jsonl", scheduler=address,
                                       progress=False)
    finally:
        for proc in (worker, scheduler):
            if proc is not None:
                proc.terminate()
                proc.wait(timeout=30)
    assert without_wall_time(result.records[SHORT.name]) == without_wall_time(serial_records)


def test_a_rerun_resumes_and_flies_only_what_is_missing(serial_records, tmp_path):
    path = tmp_path / "l.jsonl"
    path.write_text("".join(json.dumps(r) + "\n" for r in serial_records[:2]) + '{"cut short\n')
    result = campaign.run_campaign([SHORT], SEEDS, path, executor="serial", progress=False)
    assert result.flown == 1
    assert without_wall_time(result.records[SHORT.name]) == without_wall_time(serial_records)
    again = campaign.run_campaign([SHORT], SEEDS, path, executor="serial", progress=False)
    assert again.flown == 0 and len(again.records[SHORT.name]) == len(SEEDS)


def test_records_of_other_parameters_or_code_are_never_reused(serial_records, tmp_path):
    path = tmp_path / "l.jsonl"
    other_params = {**serial_records[0], "params_hash": "0" * 16}
    other_code = {**serial_records[1], "code": "0123456789ab"}
    path.write_text(json.dumps(other_params) + "\n" + json.dumps(other_code) + "\n")
    result = campaign.run_campaign([SHORT], SEEDS, path, executor="serial", progress=False)
    assert result.flown == len(SEEDS)
    # A changed parameter changes the hash, so a tuned overlay never resumes from the defaults' file.
    tuned = campaign.Row(profile="ideal", time_limit_s=4.0, overlay=(("landing_planner", "rate_hz", 50.0),))
    assert campaign.params_hash(tuned) != campaign.params_hash(SHORT)


def test_a_replayed_record_reproduces_its_landing_bit_for_bit(landed, tmp_path):
    path, rec = landed
    r = campaign.replay(path, 0)
    assert r["differences"] == {}
    assert r["replayed"]["planar_error_m"] == rec["planar_error_m"]
    # ... and the comparison can fail: a record that says otherwise is caught.
    tampered = tmp_path / "tampered.jsonl"
    tampered.write_text(json.dumps({**rec, "u1_hf_rms_n": rec["u1_hf_rms_n"] + 1e-12}) + "\n")
    assert set(campaign.replay(tampered, 0)["differences"]) == {"u1_hf_rms_n"}
    with pytest.raises(IndexError):
        campaign.replay(path, 5)


def test_the_command_line_refuses_bad_rows_seeds_and_replays(tmp_path, capsys):
    assert campaign.main(["--json", str(tmp_path / "x.json"), "--rows", "fast/dob/reality"]) == 2
    assert "planner/controller/profile" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        campaign.main(["--json", str(tmp_path / "x.json"), "--seeds", "9-3"])
    with pytest.raises(SystemExit):
        campaign.main(["--replay", "no-index"])
    assert campaign.main(["--replay", f"{tmp_path / 'missing.jsonl'}:0"]) == 2


def test_the_seed_split_holds_the_readme_seeds_out_of_tuning():
    readme = range(*campaign.README_SEEDS)
    assert not campaign.overlaps(readme, campaign.TUNING_SEEDS)
    assert campaign.overlaps(readme, campaign.EVALUATION_SEEDS)
    assert campaign.overlaps(range(4990, 5010), campaign.EVALUATION_SEEDS)
    assert campaign.parse_seeds("5000-5199") == range(5000, 5200)


# -- statistics against hand-computed values -------------------------------------------------------

def test_wilson_interval_matches_the_hand_computed_one():
    lo, hi = stats.wilson(8, 10)  # p = 0.8, z = 1.96: centre 0.71675, half-width 0.22658
    assert (lo, hi) == (pytest.approx(0.49016, abs=1e-4), pytest.approx(0.94333, abs=1e-4))
    lo, hi = stats.wilson(10, 10)  # all successes: the upper end is 1, the lower n / (n + z^2)
    assert hi == pytest.approx(1.0) and lo == pytest.approx(10 / (10 + 1.96 ** 2), abs=1e-9)
    assert all(math.isnan(v) for v in stats.wilson(0, 0))


def test_bootstrap_interval_brackets_the_statistic_and_collapses_on_a_constant():
    assert stats.bootstrap_ci([0.05] * 20) == (pytest.approx(0.05), pytest.approx(0.05))
    x = [0.01 * i for i in range(1, 41)]
    lo, hi = stats.bootstrap_ci(x)
    # The mean 0.205 with standard error 0.1154 / sqrt(40) = 0.0182: about +-0.036.
    assert lo < 0.205 < hi and hi - lo == pytest.approx(2 * 1.96 * 0.01825, rel=0.15)
    assert stats.bootstrap_ci(x) == stats.bootstrap_ci(x)  # a fixed generator: tables reproduce


def test_row_summary_counts_every_landing():
    def rec(seed, ok, err, reason="landed", u1=1.0):
        return {"seed": seed, "success": ok, "planar_error_m": err, "reason": reason,
                "time_to_land_s": 10.0 if ok else None, **{k: u1 for k in EFFORT_KEYS},
                "touchdown_speed_mps": None if err is None else 0.5 + err}

    records = [rec(1, True, 0.02), rec(2, True, 0.04), rec(3, True, 0.12),
               rec(4, False, 0.9, "touched down on the ground", u1=4.0),
               rec(5, False, None, "no touchdown within 90 s (phase DESCEND)")]
    row = stats.summarise(records, half_diagonal_m=0.6)
    assert row["n"] == 5 and row["successes"] == 3 and row["n_touchdowns"] == 4
    assert row["success_ci95"] == stats.wilson(3, 5)
    assert row["mean_error_m"]["value"] == pytest.approx((0.02 + 0.04 + 0.12 + 0.9) / 4)
    assert row["median_error_m"]["value"] == pytest.approx((0.04 + 0.12) / 2)
    assert row["mean_error_successes_m"]["value"] == pytest.approx(0.06)
    including = row["mean_error_including_failures_m"]["value"]
    assert including == pytest.approx((0.02 + 0.04 + 0.12 + 0.9 + 0.6) / 5)
    assert row["failures"] == {"no touchdown within 90 s (phase DESCEND)": [5],
                               "touched down on the ground": [4]}
    assert row["u1_hf_rms_n_mean"] == pytest.approx(1.6) and row["u1_hf_rms_n_max"] == pytest.approx(4.0)
    assert row["mean_time_to_land_s"] == pytest.approx(10.0)
    # Over the four touchdowns (the landing with none has no contact speed): 0.52, 0.54, 0.62, 1.4.
    assert row["touchdown_speed_mps_mean"] == pytest.approx(0.77)
    assert row["touchdown_speed_mps_max"] == pytest.approx(1.4)
    lo, hi = row["mean_error_m"]["ci95"]
    assert lo <= row["mean_error_m"]["value"] <= hi
    empty = stats.summarise([rec(9, False, None, "crash: tipped over")], half_diagonal_m=0.6)
    assert empty["mean_error_m"]["value"] is None and empty["failures"] == {"crash": [9]}
    assert empty["mean_error_including_failures_m"]["value"] == pytest.approx(0.6)
