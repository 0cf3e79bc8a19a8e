#!/usr/bin/env python3
"""Sensitivity table (issue 13): the ideal profile, each degradation of the reality profile alone,
and the whole reality profile, on identical randomized landings.

    ./dev exec python bench/sensitivity.py --json out/sensitivity.json [--seed0 5000 --n 48]

In-process closed loop (precland_bringup.closed_loop: the same cores and parameters as the
nodes, one process per landing), rover at 2 m/s, randomized as the campaign randomizes
(precland_bringup.campaign.randomized). Every row flies the same seeds; a row is the ideal
profile plus the reality profile's values of one group (config/profiles/reality.yaml, by key
prefix), so the rows add up to the reality row's degradations. The estimators keep their own
parameters (config/<node>.yaml) in every row: they are never given the profile.

Seeds: the default 5000-5047 are evaluation seeds; the tracker's time-offset work was tuned
on 100-147 and the profile's models checked on 1000-1011.

Per row: success k/n with its Wilson 95 % interval, failures by reason, mean planar error of
the successful landings with a bootstrap 95 % interval, p95, and command quality from
start_landing to touchdown (precland_bringup.quality): u1 RMS above 5 Hz (N), roll/pitch
setpoint RMS above 5 Hz (deg), u1 total variation (N/s), each the mean over landings.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import multiprocessing as mp
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
from precland_bringup.closed_loop import InProcessLanding
from precland_bringup.quality import rms_above_hz, total_variation_per_s
from precland_bringup.scenario import params_file
from precland_common.core.params import load_params_file

from precland_bringup import campaign, stats

GROUPS = (  # (row, key prefixes of reality.yaml); None: the whole profile
    ("ideal", ()),
    ("camera timing", ("camera.stamp_on_arrival", "camera.latency")),
    ("state estimate", ("companion_estimate.",)),
    ("lidar", ("lidar.",)),
    ("calibration", ("calibration.mount", "calibration.focal", "calibration.principal")),
    ("optics", ("camera.distortion", "camera.exposure_s", "camera.pixy_", "calibration.distortion")),
    ("glints", ("camera.glint",)),
    ("model mismatch", ("mismatch.", "plant.battery_sag_per_min")),
    ("ground effect", ("plant.ground_effect", "plant.rotor")),
    ("platform motion", ("platform.",)),
    ("throttle steps", ("rover.throttle", "rover.accel")),
    ("reality", None),
)
CONTROL_HZ, SETPOINT_HZ = 400.0, 100.0


def row_overrides(prefixes) -> tuple[str, dict]:
    """(profile, extra rover_sim values) of one row."""
    if prefixes is None:
        return "reality", {}
    reality = load_params_file(params_file("rover_sim", "reality"), "rover_sim")
    return "ideal", {k: v for k, v in reality.items() if k.startswith(tuple(prefixes)) and prefixes}


def grouping_errors() -> list[str]:
    """Keys of reality.yaml that no row or more than one row takes (each belongs to one group)."""
    reality = load_params_file(params_file("rover_sim", "reality"), "rover_sim")
    groups = [prefixes for _, prefixes in GROUPS if prefixes]
    counts = {k: sum(k.startswith(tuple(g)) for g in groups) for k in reality}
    return [f"{k} in {n} rows" for k, n in counts.items() if n != 1]


def one(job) -> dict:
    row, seed, speed = job
    profile, extra = row_overrides(dict(GROUPS)[row])
    scn = campaign.randomized(seed, speed, "improved", "dob", profile)
    scn = dataclasses.replace(scn, extra={"rover_sim": extra})
    landing = InProcessLanding(scn)
    u1, sp = [], []  # (t, u1) at the control rate; (t, roll, pitch) per control step
    step = landing.supervisor.step

    def recorded(state, t_s, sp_xi, sp_t):
        out = step(state, t_s, sp_xi, sp_t)
        u1.append((t_s, float(out.u[0])))
        if sp_xi is not None:
            sp.append((t_s, float(sp_xi[1]), float(sp_xi[2])))
        return out

    landing.supervisor.step = recorded
    try:
        out = landing.run()
    except Exception as exc:  # a bug must show in the table, not kill the run
        return {"row": row, "seed": seed, "success": False, "reason": f"exception: {exc!r}"}
    t0, t1 = landing_window(landing, out)
    return {"row": row, "seed": seed, "success": out.success, "reason": out.reason,
            "planar_error_m": out.planar_error_m, "time_to_land_s": out.time_to_land_s,
            **command_quality(u1, sp, t0, t1)}


def landing_window(landing: InProcessLanding, out) -> tuple[float, float]:
    """(t0, t1) of the command-quality window: start_landing to touchdown (or the run's end)."""
    t1 = landing.sim.landing.t_s if landing.sim.landing is not None else out.t_end_s
    return landing.scn.start_landing_at_s, t1


def command_quality(u1, sp, t0: float, t1: float) -> dict:
    """The command-quality columns over [t0, t1] from (t, u1) at the control rate and
    (t, roll_sp, pitch_sp) per control step."""
    u = np.array([v for t, v in u1 if t0 <= t <= t1])
    # The setpoint is held between the planner's steps: sample it at its own rate.
    s = np.array([(r, p) for t, r, p in sp if t0 <= t <= t1][::int(CONTROL_HZ / SETPOINT_HZ)])
    return {"u1_rms_above_5hz_n": rms_above_hz(u, CONTROL_HZ),
            "u1_total_variation_n_per_s": total_variation_per_s(u, CONTROL_HZ),
            "attitude_sp_rms_above_5hz_deg": (math.degrees(math.hypot(rms_above_hz(s[:, 0], SETPOINT_HZ),
                                                                      rms_above_hz(s[:, 1], SETPOINT_HZ)))
                                              if len(s) > 4 else float("nan"))}


def summarise(row: str, records: list[dict], extra_means: tuple = ()) -> dict:
    """One row of the table; ``extra_means``: more per-landing keys averaged the same way."""
    ok = [r for r in records if r["success"]]
    err = np.array([r["planar_error_m"] for r in ok], dtype=float)
    failures: dict[str, int] = {}
    for r in records:
        if not r["success"]:
            kind = r["reason"].split(":")[0]
            failures[kind] = failures.get(kind, 0) + 1

    def mean_of(key):
        v = np.array([r[key] for r in records if key in r and r[key] is not None], dtype=float)
        v = v[np.isfinite(v)]
        return float(v.mean()) if len(v) else None

    return {"row": row, "n": len(records), "successes": len(ok),
            "success_ci95": stats.wilson(len(ok), len(records)), "failures": failures,
            "mean_error_m": float(err.mean()) if len(err) else None,
            "mean_error_ci95_m": stats.bootstrap_ci(err),
            "p95_error_m": float(np.percentile(err, 95)) if len(err) else None,
            "u1_rms_above_5hz_n": mean_of("u1_rms_above_5hz_n"),
            "attitude_sp_rms_above_5hz_deg": mean_of("attitude_sp_rms_above_5hz_deg"),
            "u1_total_variation_n_per_s": mean_of("u1_total_variation_n_per_s"),
            **{key: mean_of(key) for key in extra_means}}


def print_table(rows: list[dict], extra: tuple = ()) -> None:
    """The markdown table; ``extra``: more columns as (header, key, format)."""
    print("| row | success | 95 % CI | failures | mean error (cm) [95 % CI] | p95 (cm) "
          "| u1 RMS > 5 Hz (N) | att. sp RMS > 5 Hz (deg) | u1 TV (N/s) |"
          + "".join(f" {header} |" for header, _, _ in extra))
    print("|---|---|---|---|---|---|---|---|---|" + "---|" * len(extra))

    def cm(v):
        return "-" if v is None or not math.isfinite(v) else f"{100 * v:.1f}"

    def num(v, fmt):
        return "-" if v is None or not math.isfinite(v) else format(v, fmt)

    for r in rows:
        lo, hi = r["success_ci95"]
        elo, ehi = r["mean_error_ci95_m"]
        fails = ", ".join(f"{k} {v}" for k, v in r["failures"].items()) or "-"
        print(f"| {r['row']} | {r['successes']}/{r['n']} | {100 * lo:.0f}-{100 * hi:.0f} % | {fails} "
              f"| {cm(r['mean_error_m'])} [{cm(elo)}, {cm(ehi)}] | {cm(r['p95_error_m'])} "
              f"| {r['u1_rms_above_5hz_n']:.2f} | {r['attitude_sp_rms_above_5hz_deg']:.2f} "
              f"| {r['u1_total_variation_n_per_s']:.0f} |"
              + "".join(f" {num(r[key], fmt)} |" for _, key, fmt in extra))


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """The options every in-process table over the evaluation seeds takes."""
    parser.add_argument("--json", type=Path, required=True)
    parser.add_argument("--seed0", type=int, default=5000)
    parser.add_argument("--n", type=int, default=48)
    parser.add_argument("--speed", type=float, default=2.0)
    parser.add_argument("--workers", type=int, default=2)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_run_arguments(parser)
    parser.add_argument("--rows", default=",".join(r for r, _ in GROUPS))
    args = parser.parse_args(argv)
    rows = args.rows.split(",")
    unknown = [r for r in rows if r not in dict(GROUPS)]
    if unknown:
        parser.error(f"--rows: unknown {unknown}; known: {[r for r, _ in GROUPS]}")
    if grouping_errors():
        parser.error(f"GROUPS must take each reality.yaml key once: {grouping_errors()}")
    jobs = [(row, seed, args.speed) for row in rows for seed in range(args.seed0, args.seed0 + args.n)]
    # The commit the run starts from (a commit made while it runs must not be credited).
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    t0 = time.monotonic()
    with mp.get_context("fork").Pool(max(1, args.workers)) as pool:
        records = pool.map(one, jobs, chunksize=1)
    summary = [summarise(row, [r for r in records if r["row"] == row]) for row in rows]
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"commit": commit, "speed_mps": args.speed,
                                     "seeds": [args.seed0, args.seed0 + args.n - 1],
                                     "loop": "in-process", "rows": summary, "landings": records}, indent=1))
    print_table(summary)
    print(f"{len(jobs)} landings, seeds {args.seed0}-{args.seed0 + args.n - 1}, "
          f"{args.speed} m/s, in-process, {time.monotonic() - t0:.0f} s wall; json: {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
