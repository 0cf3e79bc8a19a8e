#!/usr/bin/env python3
"""Vehicle path (issue 15, item 6): what a stock flight controller costs the landing, on identical landings.

    ./dev exec python bench/vehicle_path.py --json out/vehicle_path.json [--seed0 5000 --n 48]
        [--profiles ideal,reality] [--paths dob,fcu_normalized,fcu_climb_rate]

Rows (``LandingScenario.vehicle_path``, precland_bringup.fcu_attitude):

* ``dob``: the DOB controller flies the vehicle directly (u1..u4), as in the paper;
* ``fcu_normalized``: what the bridge's ``thrust_mode normalized`` gives on a stock FCU: the
  FCU's attitude cascade (ArduCopter defaults, 400 Hz) tracks the planner's attitude setpoint,
  the collective is the DOB controller's u1 (thrust = hover_throttle u1 / hover_thrust_n);
* ``fcu_climb_rate``: ``thrust_mode climb_rate`` (ArduCopter's default): the same attitude
  cascade, and the FCU's altitude loop flies the bridge's climb rate v = k (z_sp - z)
  (2.5 m/s up, 1.5 m/s down); the DOB u1 is unused.

Both FCU rows get the bridge's messages at its 50 Hz setpoint rate. Optional rows (``--paths``):
``dob_retuned``, ``fcu_normalized_retuned``, ``fcu_climb_rate_retuned``: the same with the
planner's horizontal gains halved (RETUNED: k_v 6 -> 3 /s, k_p 2.5 -> 1.25 /s), for a velocity
loop well inside the stock attitude loop's bandwidth. In-process closed loop
(precland_bringup.closed_loop), rover at 2 m/s, randomized as the campaign randomizes; every row
flies the same seeds (5000-5047 are the evaluation seeds, as bench/sensitivity.py).

Per row, as bench/sensitivity.py (its helpers): success k/n with its Wilson 95 % interval,
failures by reason, mean planar error of the successful landings with a bootstrap 95 % interval,
p95, and command quality from start_landing to touchdown, each the mean over landings: u1 RMS
above 5 Hz and u1 total variation (N, N/s; the u1 the motors are asked for: the DOB's or the
FCU's), roll/pitch setpoint RMS above 5 Hz (deg), and the RMS of the achieved attitude's
roll/pitch error against the setpoint (deg, ground truth).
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

import numpy as np
from precland_bringup.closed_loop import InProcessLanding
from precland_bringup.scenario import PROFILES, VEHICLE_PATHS
from precland_common.core.rotations import euler_from_quat
from sensitivity import add_run_arguments, command_quality, landing_window, print_table, summarise

from precland_bringup import campaign

ATT_ERR_KEY = "attitude_error_rms_deg"
RETUNED = {"velocity_gain_per_s": 3.0, "position_gain_per_s": 1.25}  # landing_planner, config: 6.0, 2.5
ROWS = {path: (path, {}) for path in VEHICLE_PATHS}  # row -> (vehicle_path, landing_planner overrides)
ROWS.update({f"{path}_retuned": (path, RETUNED) for path in VEHICLE_PATHS})


def one(job) -> dict:
    profile, name, seed, speed = job
    row = f"{profile} {name}"
    path, planner = ROWS[name]
    scn = dataclasses.replace(campaign.randomized(seed, speed, "improved", "dob", profile), vehicle_path=path,
                              extra={"landing_planner": planner} if planner else {})
    landing = InProcessLanding(scn)
    sp_now = [None]
    u1, sp, att = [], [], []  # (t, u1 to the motors); (t, roll_sp, pitch_sp); (t, roll/pitch error deg)
    supervisor_step, sim_step = landing.supervisor.step, landing.sim.step

    def recorded_supervisor(state, t_s, sp_xi, sp_t):
        sp_now[0] = sp_xi
        if sp_xi is not None:
            sp.append((t_s, float(sp_xi[1]), float(sp_xi[2])))
        return supervisor_step(state, t_s, sp_xi, sp_t)

    def recorded_sim(u):
        t = landing.sim.t_s
        u1.append((t, float(u[0])))
        if sp_now[0] is not None:
            rp = euler_from_quat(landing.sim.truth.q_WB_xyzw)[:2]
            att.append((t, math.degrees(math.hypot(rp[0] - sp_now[0][1], rp[1] - sp_now[0][2]))))
        return sim_step(u)

    landing.supervisor.step, landing.sim.step = recorded_supervisor, recorded_sim
    try:
        out = landing.run()
    except Exception as exc:  # a bug must show in the table, not kill the run
        return {"row": row, "seed": seed, "success": False, "reason": f"exception: {exc!r}"}
    t0, t1 = landing_window(landing, out)
    e = np.array([v for t, v in att if t0 <= t <= t1])
    return {"row": row, "profile": profile, "vehicle_path": path, "seed": seed, "success": out.success,
            "reason": out.reason, "planar_error_m": out.planar_error_m, "time_to_land_s": out.time_to_land_s,
            **command_quality(u1, sp, t0, t1),
            ATT_ERR_KEY: float(np.sqrt(np.mean(e ** 2))) if len(e) else float("nan"),
            "fcu_saturated_steps": (landing.vehicle_path.attitude.saturated_steps
                                    if landing.vehicle_path is not None else None)}


def row_summary(row: str, records: list[dict]) -> dict:
    out = summarise(row, records, extra_means=(ATT_ERR_KEY,))  # bench/sensitivity.py's columns, and ours
    profile, name = row.split(" ")
    path, planner = ROWS[name]
    out.update(profile=profile, vehicle_path=path, landing_planner_overrides=planner)
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    add_run_arguments(parser)  # --json, --seed0 5000, --n 48, --speed 2, --workers 2
    parser.add_argument("--profiles", default="ideal")
    parser.add_argument("--paths", default=",".join(VEHICLE_PATHS))
    args = parser.parse_args(argv)
    profiles, paths = args.profiles.split(","), args.paths.split(",")
    bad = [p for p in profiles if p not in PROFILES] + [p for p in paths if p not in ROWS]
    if bad:
        parser.error(f"unknown {bad}; profiles {list(PROFILES)}, paths {list(ROWS)}")
    rows = [f"{profile} {path}" for profile in profiles for path in paths]
    jobs = [(profile, path, seed, args.speed) for profile in profiles for path in paths
            for seed in range(args.seed0, args.seed0 + args.n)]
    # The commit the run starts from (a commit made while it runs must not be credited), and whether
    # the work tree differed from it.
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True).stdout.strip()
    dirty = bool(subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], capture_output=True,
                                text=True).stdout.strip())
    t0 = time.monotonic()
    with mp.get_context("fork").Pool(max(1, args.workers)) as pool:
        records = pool.map(one, jobs, chunksize=1)
    summary = [row_summary(row, [r for r in records if r["row"] == row]) for row in rows]
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"commit": commit, "work_tree_modified": dirty, "profiles": profiles,
                                     "speed_mps": args.speed, "seeds": [args.seed0, args.seed0 + args.n - 1],
                                     "loop": "in-process", "rows": summary, "landings": records}, indent=1))
    print_table(summary, extra=(("att. error RMS (deg)", ATT_ERR_KEY, ".2f"),))
    print(f"{len(jobs)} landings, seeds {args.seed0}-{args.seed0 + args.n - 1}, {args.speed} m/s, "
          f"profiles {','.join(profiles)}, in-process, commit {commit[:7]}{' + changes' if dirty else ''}, "
          f"{time.monotonic() - t0:.0f} s wall; json: {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
