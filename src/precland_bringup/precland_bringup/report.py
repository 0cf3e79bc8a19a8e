"""Landing report from a recording: plots like the paper's Fig. 12-15 and a Table-5 row.

Everything comes from the bag (rosbags reader, no rclpy), so a report can be
made again from any recorded run: ``python -m precland_bringup.report BAG OUT``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from ir_beacon_tracker.core.geometry import intersect_plane
from precland_common.core.camera import CameraMount
from precland_common.core.rotations import euler_from_quat, rotation_from_quat
from precland_common.ros import interfaces as itf
from precland_common.ros.conversions import camera_model_from_info

from precland_bringup.quality import EFFORT_KEYS, command_effort, tilt_from_quat
from precland_bringup.recorder import read_bag

DESCENT_PHASES = ("DESCEND", "FINAL_APPROACH")


def _t(msg) -> float:
    return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9


def _xyz(v) -> list:
    return [v.x, v.y, v.z]


@dataclass
class Series:
    t: list = field(default_factory=list)
    v: list = field(default_factory=list)

    def add(self, t, v):
        if self.t and t == self.t[-1]:
            return  # one sample per stamp: a copy (the lockstep simulator's resend, a peer's answer to it)
        self.t.append(t)
        self.v.append(v)

    def arrays(self):
        return np.asarray(self.t, dtype=float), np.asarray(self.v, dtype=float)


def load_run(bag: Path) -> dict:
    """Time series of everything the report plots, keyed by name."""
    s = {k: Series() for k in ("quad", "rover", "odom_euler", "odom_z", "rel_est", "rel_vel_est",
                               "visible", "sp_z", "sp_euler", "wrench", "range")}
    planner, events = [], []
    camera: dict = {}  # "model": the first camera_info; "mount": base_link -> camera_optical
    for topic, ros_type, t_ns, msg in read_bag(bag):
        if topic == itf.CAMERA_INFO and "model" not in camera:
            camera["model"] = camera_model_from_info(msg)
        elif topic == itf.TF_STATIC:
            for tf in msg.transforms:
                if tf.child_frame_id.endswith("camera_optical") and tf.header.frame_id.endswith("base_link"):
                    r = tf.transform.rotation
                    R_BC = rotation_from_quat(np.array([r.x, r.y, r.z, r.w]))
                    camera["mount"] = CameraMount(tuple(R_BC.ravel()), tuple(_xyz(tf.transform.translation)))
        elif topic == itf.SIM_QUAD_TRUTH:
            s["quad"].add(_t(msg), _xyz(msg.pose.pose.position) + _quat(msg))
        elif topic == itf.SIM_ROVER_TRUTH:
            s["rover"].add(_t(msg), _xyz(msg.pose.pose.position) + _quat(msg))
        elif topic == itf.QUAD_ODOM:
            s["odom_euler"].add(_t(msg), list(euler_from_quat(np.array(_quat(msg)))))
            s["odom_z"].add(_t(msg), msg.pose.pose.position.z)
        elif topic == itf.LANDING_TARGET_ODOM:
            s["rel_est"].add(_t(msg), _xyz(msg.pose.pose.position))
            s["rel_vel_est"].add(_t(msg), _xyz(msg.twist.twist.linear))
        elif topic == itf.LANDING_TARGET_VISIBLE:
            if ros_type == "std_msgs/msg/Bool":  # a bag from before the stamped type: its receive time
                s["visible"].add(t_ns * 1e-9, float(msg.data))
            else:
                s["visible"].add(_t(msg), float(msg.visible))
        elif topic == itf.SETPOINT_ATT_ALT:
            s["sp_z"].add(_t(msg), msg.pose.position.z)
            o = msg.pose.orientation
            s["sp_euler"].add(_t(msg), list(euler_from_quat(np.array([o.x, o.y, o.z, o.w]))))
        elif topic == itf.WRENCH_CMD:
            w = msg.wrench
            s["wrench"].add(_t(msg), [w.force.z, w.torque.x, w.torque.y, w.torque.z])
        elif topic == itf.QUAD_RANGE:
            s["range"].add(_t(msg), msg.range)
        elif topic == itf.PLANNER_STATE:
            planner.append(json.loads(msg.data))
        elif topic == itf.SIM_EVENTS:
            events.append(json.loads(msg.data))
    run = {k: v.arrays() for k, v in s.items()}
    run["planner"] = planner
    run["events"] = events
    run["camera"] = camera
    return run


def _quat(msg) -> list:
    o = msg.pose.pose.orientation
    return [o.x, o.y, o.z, o.w]


def landing_row(run: dict, success_radius_m: float | None = None) -> dict:
    """Table 5 row: x, y and planar error at touchdown, time from descent start, success."""
    final = run["events"][-1] if run["events"] else {}
    td = final.get("touchdown")
    contacts = final.get("touchdowns") or []
    descent_t = next((p["t"] for p in run["planner"] if p["phase"] in DESCENT_PHASES), None)
    row = {"touchdown": td is not None, "surface": td["surface"] if td else None,
           "x_error_m": td["x_platform_m"] if td else None,
           "y_error_m": td["y_platform_m"] if td else None,
           "planar_error_m": td["error_m"] if td else None,
           "descent_start_t_s": descent_t,
           "time_to_land_s": (td["t_s"] - descent_t) if td and descent_t is not None else None,
           "crash": final.get("crash"),
           # The first contact's |vertical speed| (the gear's load; as the campaign's record).
           "touchdown_speed_mps": abs(contacts[0]["vertical_speed_mps"]) if contacts else None,
           "contacts": len(contacts),
           "lockstep_timeouts": final.get("lockstep_timeouts"),
           "final_phase": run["planner"][-1]["phase"] if run["planner"] else None}
    row["success"] = bool(td and td["surface"] == "platform" and not td["crashed"]
                          and final.get("crash") is None)
    row["effort"] = landing_effort(run, td["t_s"] if td else None)
    return row


def landing_effort(run: dict, touchdown_t_s: float | None) -> dict:
    """The campaign's command-quality figures (precland_bringup.quality.command_effort) of a recorded
    landing: /dob/wrench_cmd and the attitude setpoint from the planner's start to the touchdown."""
    start = next((p["t"] for p in run["planner"] if p["phase"] not in ("IDLE", "UNCONFIGURED")), None)
    if "wrench" not in run:  # the start script's summary without a recording (--no-record)
        return {k: None for k in EFFORT_KEYS}
    tw, w = run["wrench"]
    ts, sp = run["sp_euler"]
    tq, q = run["quad"]
    if start is None or len(tw) < 4 or len(ts) < 4:
        return {k: None for k in EFFORT_KEYS}
    t1 = touchdown_t_s if touchdown_t_s is not None else max(tw[-1], ts[-1])

    def window(t, v):
        keep = (t >= start) & (t <= t1)
        return t[keep], v[keep]

    tw, w = window(tw, w)
    ts, sp = window(ts, sp)
    _, q = window(tq, q) if len(tq) else (tq, np.zeros((0, 7)))

    def rate(t):  # the recorded stream's rate (Hz), from its median sample interval
        return 1.0 / float(np.median(np.diff(t))) if len(t) > 1 else float("nan")

    e = command_effort(w, rate(tw), sp[:, :2], rate(ts), tilt_from_quat(q[:, 3:7]) if len(q) else [])
    return {k: None if not np.isfinite(v) else v for k, v in e.items()}


def _relative_truth(run):
    tq, q = run["quad"]
    tr, r = run["rover"]
    if len(tq) == 0 or len(tr) == 0:
        return tq, np.zeros((0, 3)), np.zeros((0, 3))
    r_on_q = np.column_stack([np.interp(tq, tr, r[:, i]) for i in range(3)])
    rel = r_on_q - q[:, :3]
    dt = np.gradient(tq) if len(tq) > 1 else np.ones(1)
    rel_vel = np.gradient(rel, axis=0) / dt[:, None]
    return tq, rel, rel_vel


def camera_footprint_W(p_W_m, q_WB_xyzw, camera: dict, plane_z_m: float) -> np.ndarray | None:
    """(4, 2) map x, y where the image corners' rays meet the plane z = plane_z_m: the tracker's
    own back-projection (CameraModel.pixels_to_normalised, distortion included, then
    geometry.intersect_plane) of ``camera`` ("model", "mount"); None when a corner's ray does not
    come down to the plane (the view reaches the horizon)."""
    model, mount = camera["model"], camera["mount"]
    w, h = model.width_px, model.height_px
    corners = model.pixels_to_normalised(np.array([(-0.5, -0.5), (w - 0.5, -0.5), (w - 0.5, h - 0.5),
                                                   (-0.5, h - 0.5)]))
    R_WB = rotation_from_quat(np.asarray(q_WB_xyzw, dtype=float))
    height_m = float(p_W_m[2]) - plane_z_m
    out = []
    for n_C in corners:
        rel = intersect_plane(n_C, R_WB, mount, height_m)
        if rel is None:
            return None
        out.append(np.asarray(p_W_m, dtype=float)[:2] + rel[:2])
    return np.array(out)


def _inside(poly: np.ndarray, point) -> bool:
    """Point in a convex quadrilateral (corners in order, either winding)."""
    p = np.asarray(point, dtype=float)
    sides = []
    for i in range(4):
        edge, to_p = poly[(i + 1) % 4] - poly[i], p - poly[i]
        sides.append(float(edge[0] * to_p[1] - edge[1] * to_p[0]))  # z of edge x (point - corner)
    return all(c >= 0.0 for c in sides) or all(c <= 0.0 for c in sides)


def _footprints(run: dict) -> list[tuple]:
    """(vehicle x-y, target x-y, target yaw, footprint (4, 2) or None) at each whole second from
    the planner's start, map frame; [] without the camera's calibration in the recording."""
    tq, q = run["quad"]
    tr, r = run["rover"]
    camera = run.get("camera", {})
    if not (len(tq) and len(tr) and {"model", "mount"} <= set(camera)):
        return []
    start = next((p["t"] for p in run["planner"] if p["phase"] not in ("IDLE", "UNCONFIGURED")), tq[0])
    out = []
    for t in np.arange(np.ceil(max(start, tq[0], tr[0])), min(tq[-1], tr[-1]) + 1e-9, 1.0):
        i, j = min(int(np.searchsorted(tq, t)), len(tq) - 1), min(int(np.searchsorted(tr, t)), len(tr) - 1)
        yaw = float(euler_from_quat(r[j, 3:7])[2])
        out.append((q[i, :2], r[j, :2], yaw, camera_footprint_W(q[i, :3], q[i, 3:7], camera, float(r[j, 2]))))
    return out


def plot_top_view(ax_map, ax_target, run: dict) -> None:
    """Both paths from above with the camera's footprint on the target's plane at each whole
    second (green: the target inside it, red: outside), in the map (``ax_map``) and in the
    target's frame (``ax_target``: x along its heading, y to its left, the platform drawn)."""
    tq, q = run["quad"]
    tr, r = run["rover"]
    if len(tq):
        ax_map.plot(q[:, 0], q[:, 1], lw=1.0, label="quadcopter (truth)")
    if len(tr):
        ax_map.plot(r[:, 0], r[:, 1], lw=1.0, label="landing target (truth)")
    for p_V, p_T, yaw, poly in _footprints(run):
        c, s = math.cos(yaw), math.sin(yaw)
        to_target = np.array([[c, s], [-s, c]])  # map -> target frame (rotate by -yaw)
        ax_target.plot(*(to_target @ (p_V - p_T)), "k.", ms=3)
        if poly is None:
            continue
        colour = "g" if _inside(poly, p_T) else "r"
        ax_map.fill(poly[:, 0], poly[:, 1], color=colour, alpha=0.2, lw=0.6, edgecolor=colour)
        rel = (poly - p_T) @ to_target.T
        ax_target.fill(rel[:, 0], rel[:, 1], fill=False, lw=0.5, edgecolor=colour, alpha=0.6)
        ax_map.plot(*p_V, "k.", ms=2)
        ax_map.plot(*p_T, "kx", ms=3)
    half_l, half_w = 0.95 / 2, 0.75 / 2  # the platform (rover_sim's default)
    ax_target.plot([-half_l, half_l, half_l, -half_l, -half_l], [-half_w, -half_w, half_w, half_w, -half_w],
                   "b-", lw=1.5, label="platform")
    ax_target.plot(0.0, 0.0, "bx")
    ax_target.set_xlabel("along the target's heading [m]")
    ax_target.set_ylabel("to its left [m]")
    ax_target.set_title("in the target's frame: footprints and the vehicle (.)", fontsize=9)
    for ax in (ax_map, ax_target):
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    ax_map.set_xlabel("x in map [m]")
    ax_map.set_ylabel("y in map [m]")


def plot_report(run: dict, out: Path, title: str = "") -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out.mkdir(parents=True, exist_ok=True)
    paths = []

    def save(fig, name):
        fig.tight_layout()
        path = out / name
        fig.savefig(path, dpi=100)
        plt.close(fig)
        paths.append(path)

    tq, q = run["quad"]
    tr, r = run["rover"]
    t_rel, rel_truth, rel_vel_truth = _relative_truth(run)
    te, rel_est = run["rel_est"]
    tv_, rel_vel_est = run["rel_vel_est"]

    fig, ax = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
    for i, axis in enumerate("xy"):
        if len(tq):
            ax[0, i].plot(tq, q[:, i], label="quadcopter")
        if len(tr):
            ax[0, i].plot(tr, r[:, i], label="landing target")
        ax[0, i].set_ylabel(f"{axis} in map [m]")
        ax[1, i].plot(t_rel, rel_truth[:, i], color="k", lw=0.8, label="truth")
        if len(te):
            ax[1, i].plot(te, rel_est[:, i], ".", ms=2, label="tracker")
        ax[1, i].set_ylabel(f"relative {axis} [m]")
        ax[2, i].plot(t_rel, rel_vel_truth[:, i], color="k", lw=0.8, label="truth")
        if len(tv_):
            ax[2, i].plot(tv_, rel_vel_est[:, i], ".", ms=2, label="tracker")
        ax[2, i].set_ylabel(f"relative v{axis} [m/s]")
        ax[2, i].set_xlabel("t [s]")
        for a in ax[:, i]:
            a.grid(alpha=0.3)
    ax[0, 0].legend()
    ax[1, 0].legend()
    fig.suptitle(f"Fig. 12: approach of the landing target {title}")
    save(fig, "fig12_approach.png")

    fig, ax = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    tsp, spz = run["sp_z"]
    ax[0].plot(tsp, spz, label="altitude setpoint")
    ax[0].set_ylabel("z setpoint [m]")
    if len(t_rel):
        horiz = np.hypot(rel_truth[:, 0], rel_truth[:, 1])
        height = np.maximum(-rel_truth[:, 2], 0.0)
        ax[1].plot(t_rel, np.degrees(np.arctan2(height, horiz)))
    ax[1].set_ylabel("approach angle [deg]\n(atan height / horizontal)")
    tz, z = run["odom_z"]
    ax[2].plot(tz, z, label="state estimate z")
    trg, rg = run["range"]
    if len(trg):
        ax[2].plot(trg, rg, label="lidar range", lw=0.8)
    if len(tq):
        ax[2].plot(tq, q[:, 2], label="truth z", lw=0.8)
    ax[2].set_ylabel("altitude [m]")
    ax[2].legend()
    tvis, vis = run["visible"]
    ax[3].step(tvis, vis, where="post")
    ax[3].set_ylabel("target visible")
    ax[3].set_xlabel("t [s]")
    for a in ax:
        a.grid(alpha=0.3)
    fig.suptitle(f"Fig. 13: altitude setpoint, approach angle, altitude, visibility {title}")
    save(fig, "fig13_altitude.png")

    fig, ax = plt.subplots(4, 1, figsize=(9, 9), sharex=True)
    tw, w = run["wrench"]
    for i, label in enumerate(("u1 [N]", "u2 [N m]", "u3 [N m]", "u4 [N m]")):
        if len(tw):
            ax[i].plot(tw, w[:, i], lw=0.7)
        ax[i].set_ylabel(label)
        ax[i].grid(alpha=0.3)
    ax[-1].set_xlabel("t [s]")
    fig.suptitle(f"Fig. 14: control inputs {title}")
    save(fig, "fig14_control.png")

    fig, ax = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    to, eul = run["odom_euler"]
    ts_, sp_eul = run["sp_euler"]
    for i, label in enumerate(("roll [deg]", "pitch [deg]", "yaw [deg]")):
        if len(ts_):
            ax[i].plot(ts_, np.degrees(sp_eul[:, i]), color="k", lw=0.8, label="setpoint")
        if len(to):
            ax[i].plot(to, np.degrees(eul[:, i]), lw=0.8, label="state estimate")
        ax[i].set_ylabel(label)
        ax[i].grid(alpha=0.3)
    ax[0].legend()
    ax[-1].set_xlabel("t [s]")
    fig.suptitle(f"Fig. 15: attitude {title}")
    save(fig, "fig15_attitude.png")

    fig, ax = plt.subplots(1, 2, figsize=(15, 7.5))
    plot_top_view(ax[0], ax[1], run)
    fig.suptitle(f"Top view: the camera's footprint on the target's plane each second (green: the target "
                 f"in it, red: not; x: target, .: vehicle) {title}", fontsize=10)
    save(fig, "fig16_top_view.png")
    return paths


def table_markdown(rows: list[dict]) -> str:
    def cm(v):
        return "-" if v is None else f"{100 * v:.1f}"

    lines = ["| run | x error (cm) | y error (cm) | planar error (cm) | descent -> touchdown (s) "
             "| first contact (m/s), contacts | success |",
             "|---|---|---|---|---|---|---|"]
    for i, row in enumerate(rows, 1):
        t = "-" if row["time_to_land_s"] is None else f"{row['time_to_land_s']:.1f}"
        vz = row.get("touchdown_speed_mps")
        contact = "-" if vz is None else f"{vz:.2f}, {row.get('contacts', 0)}"
        lines.append(f"| {i} | {cm(row['x_error_m'])} | {cm(row['y_error_m'])} | "
                     f"{cm(row['planar_error_m'])} | {t} | {contact} | {'yes' if row['success'] else 'no'} |")
    effort = [row.get("effort") or {} for row in rows]
    if any(e.get("u1_hf_rms_n") is not None for e in effort):
        lines += ["", "Command quality, start_landing to touchdown (precland_bringup.quality):", "",
                  "| run | u1 > 5 Hz RMS (N) | u1 TV (N/s) | torque > 5 Hz RMS (N m) "
                  "| att. sp > 5 Hz RMS (deg) | att. sp TV (deg/s) | att. sp peak rate (deg/s) "
                  "| att. sp max step (deg) | peak tilt (deg) |",
                  "|---|---|---|---|---|---|---|---|---|"]
        for i, e in enumerate(effort, 1):
            cells = ("-" if e.get(k) is None else f"{e[k]:.2f}" for k in EFFORT_KEYS)
            lines.append(f"| {i} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_report(bag: Path, out: Path, title: str = "") -> dict:
    run = load_run(bag)
    row = landing_row(run)
    paths = plot_report(run, Path(out), title)
    (Path(out) / "landing.json").write_text(json.dumps(row, indent=2))
    (Path(out) / "landing_table.md").write_text(table_markdown([row]) + "\n")
    row["figures"] = [str(p) for p in paths]
    return row


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description="landing report from a rosbag2 MCAP recording")
    parser.add_argument("bag", type=Path)
    parser.add_argument("out", type=Path)
    args = parser.parse_args(argv)
    row = write_report(args.bag, args.out)
    print(table_markdown([row]))
    for p in row["figures"]:
        print(f"figure: {p}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
