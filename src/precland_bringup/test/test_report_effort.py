"""The single landing's report carries the campaign's command-quality figures, from the recording."""

import math

import numpy as np
import pytest
from precland_bringup.report import landing_effort, landing_row, table_markdown


def test_effort_of_a_recorded_landing_is_taken_between_start_and_touchdown():
    tw = np.arange(0.0, 10.0, 0.0025)
    w = np.tile([26.0, 0.0, 0.0, 0.0], (len(tw), 1))
    w[tw > 9.0, 0] += 5.0 * np.sin(2 * math.pi * 50.0 * tw[tw > 9.0])  # shaking after the touchdown only
    ts = np.arange(0.0, 10.0, 0.01)
    sp = np.zeros((len(ts), 3))
    sp[ts >= 4.0, 1] = math.radians(8.0)  # one 8 deg pitch step inside the window
    sp[ts >= 0.5, 0] = 0.0
    tq = np.arange(0.0, 10.0, 0.01)
    q = np.zeros((len(tq), 7))
    q[:, 6] = 1.0
    run = {"planner": [{"t": 0.0, "phase": "IDLE"}, {"t": 1.0, "phase": "START"}],
           "wrench": (tw, w), "sp_euler": (ts, sp), "quad": (tq, q)}
    e = landing_effort(run, touchdown_t_s=8.0)
    assert e["u1_hf_rms_n"] == pytest.approx(0.0, abs=1e-9)  # the shaking after 9 s is outside
    assert e["att_sp_max_step_deg"] == pytest.approx(8.0)
    assert e["peak_tilt_deg"] == pytest.approx(0.0, abs=1e-6)
    assert "| 1 | 0.00 |" in table_markdown([{"x_error_m": 0.01, "y_error_m": 0.0, "planar_error_m": 0.01,
                                               "time_to_land_s": 5.0, "success": True, "effort": e}])
    assert landing_effort({"planner": run["planner"]}, 8.0)["u1_hf_rms_n"] is None  # --no-record


def test_the_landing_row_reports_the_first_contact_speed_and_the_contacts():
    def contact(t_s, vz, error_m):
        return {"t_s": t_s, "surface": "platform", "x_platform_m": error_m, "y_platform_m": 0.0,
                "error_m": error_m, "vertical_speed_mps": vz, "relative_speed_mps": 0.1,
                "tilt_deg": 1.0, "crashed": False, "reason": ""}

    bounce = [contact(9.0, -0.62, 0.03), contact(9.2, -0.15, 0.04)]  # a bounce: scored on the last
    run = {"planner": [{"t": 1.0, "phase": "START"}, {"t": 5.0, "phase": "DESCEND"}],
           "events": [{"touchdown": bounce[-1], "touchdowns": bounce, "crash": None}]}
    row = landing_row(run)
    assert row["planar_error_m"] == pytest.approx(0.04) and row["time_to_land_s"] == pytest.approx(4.2)
    assert row["touchdown_speed_mps"] == pytest.approx(0.62) and row["contacts"] == 2
    assert "| 0.62, 2 | yes |" in table_markdown([row])
    none = landing_row({"planner": run["planner"], "events": [{"touchdown": None, "touchdowns": []}]})
    assert none["touchdown_speed_mps"] is None and none["contacts"] == 0


def test_a_resent_command_is_one_sample(tmp_path):
    """The lockstep simulator resends what it has no answer to, and the controller answers a copy
    with its command again: the report takes one sample per stamp (a copy would weigh twice in
    the command-quality figures)."""
    from geometry_msgs.msg import WrenchStamped
    from precland_bringup.recorder import bag_typestore
    from precland_bringup.report import load_run
    from precland_common.ros import interfaces as itf
    from rclpy.serialization import serialize_message
    from rosbags.rosbag2 import StoragePlugin, Writer

    with Writer(tmp_path / "bag", version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        conn = writer.add_connection("/" + itf.WRENCH_CMD, "geometry_msgs/msg/WrenchStamped",
                                     typestore=bag_typestore())
        for i, k in enumerate((0, 1, 1, 1, 2)):
            msg = WrenchStamped()
            msg.header.stamp.nanosec = 2_500_000 * k
            msg.wrench.force.z = float(10 + k)
            writer.write(conn, 1 + i, serialize_message(msg))
    t_s, u = load_run(tmp_path / "bag")["wrench"]
    assert list(t_s) == [0.0, 0.0025, 0.005] and list(u[:, 0]) == [10.0, 11.0, 12.0]
