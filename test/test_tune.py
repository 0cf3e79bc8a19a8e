"""`tune` (precland_bringup.tune): the search space is checked against the real parameters, a
trial's values become a ROS parameter overlay that the campaign reads back, evaluation seeds are
refused, and an Optuna study starts from the defaults, resumes and writes the best overlay."""

from __future__ import annotations

import json

import pytest
from precland_bringup.scenario import LandingScenario

from precland_bringup import campaign, tune


def space_file(tmp_path, body: str):
    path = tmp_path / "space.yaml"
    path.write_text(body)
    return path


@pytest.mark.parametrize("name", ["tuning.yaml", "tuning_final_approach.yaml"])
def test_the_shipped_space_names_real_parameters(name):
    dims, score = tune.load_space(tune.default_space_file().with_name(name))
    assert dims and {d.node for d in dims} <= {"landing_planner", "ir_beacon_tracker", "dob_controller"}
    defaults = tune.default_values(dims)
    for d in dims:  # the defaults are inside the space, or trial 0 would be refused by Optuna
        assert d.low <= defaults[d.key] <= d.high, d.key
    assert score.u1_hf_rms_target_n == pytest.approx(1.5)
    assert score == tune.Score()  # both shipped files score as the defaults (the README's study)


def test_the_score_adds_each_penalty_only_above_its_target():
    score = tune.Score()  # targets 1.5 N, 5 deg, 0.7 m/s

    def row(err, u1, step, vz):
        return {"mean_error_including_failures_m": {"value": err}, "u1_hf_rms_n_mean": u1,
                "att_sp_max_step_deg_mean": step, "touchdown_speed_mps_mean": vz}

    assert score(row(0.05, 1.0, 4.0, 0.6)) == pytest.approx(0.05)  # all within: the error alone
    # 0.05 + 0.05 * (2.5 - 1.5) + 0.01 * (7 - 5) + 0.1 * (1.2 - 0.7)
    assert score(row(0.05, 2.5, 7.0, 1.2)) == pytest.approx(0.05 + 0.05 + 0.02 + 0.05)
    assert score(row(0.05, None, None, None)) == pytest.approx(0.05)  # no landing measured them


@pytest.mark.parametrize("body, words", [
    ("space: {landing_planner: {no_such_gain: {low: 1, high: 2}}}", "no parameter 'no_such_gain'"),
    ("space: {landing_planner: {position_gain_per_s: {low: 2, high: 1}}}", "low < high"),
    ("space: {dob_controller: {\"dob.k_per_s[7]\": {low: 1, high: 2}}}", "not an array with element 7"),
    ("space: {moon_base: {x: {low: 1, high: 2}}}", "not a node"),
    ("space: {}", "empty search space"),
    ("space: {landing_planner: {position_gain_per_s: {low: 1, high: 2}}}\nscore: {bogus: 1}", "unknown"),
])
def test_a_bad_space_is_refused_naming_the_entry(tmp_path, body, words):
    with pytest.raises(ValueError, match=words.replace("[", r"\[").replace("]", r"\]")):
        tune.load_space(space_file(tmp_path, body))


def test_a_trial_becomes_an_overlay_the_campaign_reads_back(tmp_path):
    dims, _ = tune.load_space(space_file(tmp_path, """
space:
  landing_planner: {position_gain_per_s: {low: 1, high: 4}}
  dob_controller: {"dob.k_per_s[0]": {low: 4, high: 20}, "dob.k_per_s[2]": {low: 4, high: 40}}
"""))
    values = {"landing_planner/position_gain_per_s": 3.25, "dob_controller/dob.k_per_s[0]": 12.0,
              "dob_controller/dob.k_per_s[2]": 33.0}
    items = tune.overlay(dims, values)
    k_default = LandingScenario().node_values("dob_controller")["dob.k_per_s"]
    assert ("dob_controller", "dob.k_per_s", [12.0, k_default[1], 33.0, k_default[3]]) in items
    path = tmp_path / "overlay.yaml"
    tune.write_overlay(path, items, "a test overlay")
    assert path.read_text().startswith("# a test overlay\n/**/dob_controller:")
    assert sorted(campaign.overlay_from_file(path)) == sorted(items)
    # The campaign flies it: the overlay reaches the nodes' values.
    row = campaign.Row(overlay=campaign.overlay_from_file(path))
    assert row.scenario(0).node_values("landing_planner")["position_gain_per_s"] == 3.25


def test_evaluation_seeds_are_refused(capsys):
    with pytest.raises(SystemExit):
        tune.main(["--seeds", "4990-5001"])
    assert "overlaps the evaluation seeds" in capsys.readouterr().err


def test_a_study_starts_from_the_defaults_resumes_and_writes_the_best_overlay(tmp_path):
    space = space_file(tmp_path, "space: {landing_planner: {position_gain_per_s: {low: 1, high: 4}}}")
    out = tmp_path / "tune" / "overlay.yaml"
    # Landings cut at 3 sim seconds: the mechanics, not a tuning (every trial scores the same).
    args = ["--space", str(space), "--seeds", "0-0", "--time-limit", "3", "--executor", "serial",
            "--out", str(out)]
    assert tune.main([*args, "--trials", "2"]) == 0
    first = json.loads(out.with_suffix(".json").read_text())
    assert first["trials"] == 2 and first["seeds"] == [0, 0]
    first_record = campaign.read_records(out.parent / "landings.jsonl")[0]
    assert first_record["row"] == "2 m/s improved/dob/reality trial 0"
    import optuna

    study = optuna.load_study(study_name="precland", storage=f"sqlite:///{out.parent / 'study.db'}")
    default = LandingScenario().node_values("landing_planner")["position_gain_per_s"]
    assert study.trials[0].params == {"landing_planner/position_gain_per_s": default}
    assert tune.main([*args, "--trials", "3"]) == 0  # resumes: one more trial, not three
    storage = f"sqlite:///{out.parent / 'study.db'}"
    assert len(optuna.load_study(study_name="precland", storage=storage).trials) == 3
    assert campaign.overlay_from_file(out)[0][:2] == ("landing_planner", "position_gain_per_s")


def test_a_bad_overlay_is_refused_by_the_start_script_before_any_node_starts(tmp_path, capsys):
    from precland_bringup import landing_run

    bad = tmp_path / "bad.yaml"
    bad.write_text("landing_planner: {ros__parameters: {position_gain_per_s: 3.0}}\n: [\n")
    assert landing_run.main(["--params-file", str(bad), "--out", str(tmp_path / "run")]) == 2
    assert "--params-file" in capsys.readouterr().err
    empty = tmp_path / "empty.yaml"
    empty.write_text("/**/moon_base: {ros__parameters: {x: 1.0}}\n")
    assert landing_run.main(["--params-file", str(empty), "--out", str(tmp_path / "run")]) == 2
    assert "no '/**/<node>: ros__parameters:' section" in capsys.readouterr().err
