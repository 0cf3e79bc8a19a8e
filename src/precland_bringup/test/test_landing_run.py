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


def test_an_unwritable_output_folder_is_one_clear_error_before_any_node_starts(tmp_path, capsys):
    import os

    from precland_bringup.landing_run import main

    locked = tmp_path / "locked"
    locked.mkdir()
    os.chmod(locked, 0o500)
    try:
        if os.access(locked, os.W_OK):  # root ignores the mode bits: a path under a file then
            target = tmp_path / "a_file"
            target.write_text("")
            out = target / "landing"
        else:
            out = locked / "landing"
        assert main(["--out", str(out), "--no-record"]) == 2
    finally:
        os.chmod(locked, 0o700)
    err = capsys.readouterr().err
    assert "cannot write the outputs to" in err and str(out) in err


def test_a_full_disk_stops_the_recording_not_the_landing(tmp_path):
    """The recorder keeps the landing going, records the error, and still closes the bag."""
    import errno

    import rclpy
    from precland_bringup.recorder import BagRecorder
    from precland_common.ros import interfaces as itf

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=231)
    node = rclpy.create_node("recorder_test", context=context)
    try:
        rec = BagRecorder(node, tmp_path / "bag", topics=((itf.PLANNER_STATE, "std_msgs/msg/String",
                                                          itf.STATE_QOS),))

        def full(*_args):
            raise OSError(errno.ENOSPC, "No space left on device")

        rec._writer.write = full
        callback = rec._subs[0].callback
        callback(b"\\x00\\x01\\x00\\x00\\x01\\x00\\x00\\x00\\x00\\x00\\x00\\x00")  # raw CDR, never decoded
        callback(b"\\x00\\x01\\x00\\x00\\x01\\x00\\x00\\x00\\x00\\x00\\x00\\x00")
        assert rec.error and "No space left" in rec.error and rec.counts[itf.PLANNER_STATE] == 0
        rec.close()  # never raises; the bag's summary is written (the disk is not really full here)
        assert (tmp_path / "bag" / "metadata.yaml").is_file()
    finally:
        node.destroy_node()
        context.try_shutdown()


def test_the_clock_runs_at_the_setpoint_rate_where_the_simulator_accepts_it(tmp_path):
    """The start script's clock_rate_hz: setpoint_rate_hz (100 Hz by default), or every step (0)
    where the simulator would refuse it for the run's own parameters (250 Hz steps)."""
    from precland_bringup.landing_run import LandingRun
    from precland_bringup.scenario import LandingScenario

    def rate(extra):
        return LandingRun(LandingScenario(), tmp_path, record=False, extra_overrides=extra,
                          domain_id=0)._clock_rate_hz()

    assert rate({}) == 100.0
    assert rate({"rover_sim": {"setpoint_rate_hz": 50.0}}) == 50.0
    assert rate({"rover_sim": {"plant.control_rate_hz": 250.0}}) == 0.0
