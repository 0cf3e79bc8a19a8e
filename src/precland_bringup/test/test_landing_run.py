"""The start script's output folder: a second run replaces the first run's outputs only."""

from precland_bringup.landing_run import prepare_output


def test_a_second_run_replaces_the_previous_bag_report_and_logs(tmp_path):
    out = tmp_path / "landing"
    (out / "bag").mkdir(parents=True)
    (out / "bag" / "bag_0.mcap").write_bytes(b"old")
    (out / "report").mkdir()
    (out / "report" / "fig12_approach.png").write_bytes(b"old")
    (out / "logs").mkdir()
    (out / "logs" / "rover_sim.log").write_text("old")
    (out / "result.json").write_text("{}")
    (out / "notes.txt").write_text("mine")  # not the script's: kept
    said = []
    prepare_output(out, said.append)
    assert not (out / "bag").exists() and not (out / "report").exists() and not (out / "result.json").exists()
    assert (out / "logs").is_dir() and list((out / "logs").iterdir()) == []
    assert (out / "notes.txt").read_text() == "mine"
    assert said and "replacing the previous run's bag, report, logs, result.json" in said[0]


def test_a_fresh_folder_is_created_quietly(tmp_path):
    said = []
    prepare_output(tmp_path / "a" / "b", said.append)
    assert (tmp_path / "a" / "b" / "logs").is_dir() and said == []
