#!/usr/bin/env python3
"""Scale figures of the campaign engine (issue 14): landings per minute on 1 and 2 local Dask
workers, Dask's overhead against a plain process pool on the same landings, and the projected
wall time of a 10^5-landing sweep on N workers.

    ./dev exec python bench/campaign_scale.py --json out/campaign_scale.json [--n 24]

Every configuration flies the same landings (reality profile, 2 m/s, tuning seeds 0..n-1, full
landings) into a fresh landings file. The Dask cluster's start-up is timed apart from the
landings (a sweep pays it once); "overhead" compares the landings' wall time on 2 Dask workers with
a 2-process multiprocessing pool, with and without the start-up. The projection divides 10^5 by
the measured 2-worker rate per worker, i.e. assumes the rate per worker holds on more workers (as
it does when each worker has its own core and the scheduler is not the bottleneck: each task is
seconds long, the scheduler's cost is milliseconds).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from precland_bringup import campaign

SWEEP = 100_000
PROJECT_WORKERS = (1, 2, 8, 32, 128)


def timed_run(rows, seeds, executor: str, workers: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "landings.jsonl"
        start_s = 0.0
        if executor == "dask":
            t0 = time.monotonic()
            with campaign.dask_client(None, workers) as client:
                client.wait_for_workers(workers)
                start_s = time.monotonic() - t0
                t1 = time.monotonic()
                result = campaign.run_campaign(rows, seeds, path, "dask", workers, client=client,
                                               progress=False)
                wall = time.monotonic() - t1
        else:
            t1 = time.monotonic()
            result = campaign.run_campaign(rows, seeds, path, executor, workers, progress=False)
            wall = time.monotonic() - t1
    records = [r for recs in result.records.values() for r in recs]
    n = len(records)
    return {"executor": executor, "workers": workers, "landings": n, "startup_s": start_s, "wall_s": wall,
            "landings_per_minute": 60.0 * n / wall,
            "landings_per_minute_with_startup": 60.0 * n / (wall + start_s),
            "mean_landing_wall_s": sum(r["wall_time_s"] for r in records) / n,
            "outcomes": sorted((r["seed"], r["planar_error_m"], r["u1_hf_rms_n"]) for r in records)}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--json", type=Path, required=True)
    p.add_argument("--n", type=int, default=24, help="landings per configuration (tuning seeds 0..n-1)")
    args = p.parse_args(argv)
    rows, seeds = [campaign.Row()], range(0, args.n)
    runs = [timed_run(rows, seeds, "dask", 1), timed_run(rows, seeds, "dask", 2),
            timed_run(rows, seeds, "pool", 2)]
    d1, d2, pool = runs
    same = d1["outcomes"] == d2["outcomes"] == pool["outcomes"]
    per_worker_rate = d2["landings_per_minute"] / 2.0  # landings per minute per worker
    doc = {
        "code": campaign.code_version(), "cores": campaign.cpu_count(),
        "load_average_at_start": os.getloadavg(),
        "landings": args.n, "seeds": [0, args.n - 1], "profile": "reality", "speed_mps": 2.0,
        "runs": [{k: v for k, v in r.items() if k != "outcomes"} for r in runs],
        "identical_outcomes": same,
        "dask_overhead_vs_pool": d2["wall_s"] / pool["wall_s"] - 1.0,
        "dask_overhead_vs_pool_with_startup": (d2["wall_s"] + d2["startup_s"]) / pool["wall_s"] - 1.0,
        "speedup_2_workers": d1["wall_s"] / d2["wall_s"],
        "projected_sweep_hours": {str(n): SWEEP / (per_worker_rate * n) / 60.0 for n in PROJECT_WORKERS},
    }
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(doc, indent=1))
    print("| executor | workers | landings | cluster start (s) | wall (s) | landings/min "
          "| mean landing (s) |")
    print("|---|---|---|---|---|---|---|")
    for r in runs:
        print(f"| {r['executor']} | {r['workers']} | {r['landings']} | {r['startup_s']:.1f} "
              f"| {r['wall_s']:.1f} "
              f"| {r['landings_per_minute']:.1f} | {r['mean_landing_wall_s']:.2f} |")
    print(f"\nDask (2 workers) against the pool: {100 * doc['dask_overhead_vs_pool']:+.1f} % wall "
          f"({100 * doc['dask_overhead_vs_pool_with_startup']:+.1f} % with the cluster's start-up); "
          f"2 workers {doc['speedup_2_workers']:.2f}x 1 worker; identical outcomes on every path: {same}")
    print("projected wall time of a 10^5-landing sweep: " + ", ".join(
        f"{n} workers {h:.1f} h" for n, h in doc["projected_sweep_hours"].items()))
    print(f"json: {args.json}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
