#!/usr/bin/env python3
"""Soak: the fuzz tests of every node, run long, and the number of hostile messages they survived.

    ./dev exec python bench/fuzz_soak.py --rounds 20000 --json out/fuzz_soak.json

Runs every package's fuzz test (pytest -k fuzz) with PRECLAND_FUZZ_ROUNDS=ROUNDS; each test
attacks one running node (hostile copies of its inputs interleaved with good ones, seeded) and
appends its report (messages good and hostile by kind, outputs, violations) to a JSON-lines file.
A node that crashes, an output that is not finite or out of its bounds, or a node that does not
recover fails its test; the table counts them from the reports and pytest's outcome.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
EXPECTED_TESTS = ("dob_controller", "ir_beacon_tracker", "landing_planner", "mavros_bridge_ros_side",
                  "mavros_bridge_fcu_side", "rover_sim", "rover_sim_visible")


def _row(r: dict) -> dict:
    """One test's report as a table row: violations split into non-finite and out-of-bounds.

    Every check names a non-finite value "non-finite"; any other violation is a value outside
    its bounds (envelope, tilt limit, motor limits, frames). The bridge's ROS-side test also
    checks what reached the FCU (fcu_violations).
    """
    violations = list(r["violations"]) + list(r.get("fcu_violations", []))
    non_finite = sum("non-finite" in v for v in violations)
    recovered = r.get("recovered_outputs", r.get("recovered_odom", 0)) > 0 and not r.get("crashed", False)
    return {"test": r["test"], "good": r["good"], "hostile": r["hostile"],
            "outputs": sum(r["outputs"].values()), "crashes": int(bool(r.get("crashed", False))),
            "non_finite": non_finite, "out_of_bounds": len(violations) - non_finite,
            "recovered": recovered, "hostile_by_kind": r["hostile_by_kind"]}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=20000, help="attack rounds per fuzz test")
    parser.add_argument("--json", type=Path, default=Path("out/fuzz_soak.json"))
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        report_path = Path(tmp) / "fuzz.jsonl"
        env = dict(os.environ, PRECLAND_FUZZ_ROUNDS=str(args.rounds), PRECLAND_FUZZ_REPORT=str(report_path))
        t0 = time.monotonic()
        proc = subprocess.run([sys.executable, "-m", "pytest", "-q", "-k", "fuzz", "-p", "no:randomly",
                               "-o", "timeout=3600", str(ROOT / "src")], cwd=ROOT, env=env,
                              capture_output=True, text=True)
        wall_s = time.monotonic() - t0
        lines = report_path.read_text().splitlines() if report_path.exists() else []
        reports = [json.loads(line) for line in lines]
    outcome = [ln for ln in proc.stdout.splitlines() if " passed" in ln or " failed" in ln]
    summary_line = outcome[-1] if outcome else ""
    rows = [_row(r) for r in reports]
    missing = sorted(set(EXPECTED_TESTS) - {r["test"] for r in rows})
    total = {key: sum(r[key] for r in rows)
             for key in ("hostile", "good", "outputs", "crashes", "non_finite", "out_of_bounds")}
    total.update({"missing_reports": missing, "pytest": summary_line.strip(),
                  "pytest_returncode": proc.returncode, "wall_s": round(wall_s, 1),
                  "rounds_per_test": args.rounds})
    print("| node (fuzz test) | hostile messages | good messages | outputs checked | node crashes | "
          "non-finite outputs | out-of-bounds outputs | recovered |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['test']} | {r['hostile']:,} | {r['good']:,} | {r['outputs']:,} | {r['crashes']} | "
              f"{r['non_finite']} | {r['out_of_bounds']} | {'yes' if r['recovered'] else 'NO'} |")
    print(f"| **all** | **{total['hostile']:,}** | {total['good']:,} | {total['outputs']:,} | "
          f"**{total['crashes']}** | **{total['non_finite']}** | **{total['out_of_bounds']}** | |")
    if missing:
        print(f"no report from {missing} (the test failed before it could report): counted as failures")
    print(f"pytest: {total['pytest']} (exit {proc.returncode}); {total['wall_s']} s")
    if proc.returncode != 0:
        print(proc.stdout[-4000:], file=sys.stderr)
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"total": total, "rows": rows}, indent=2))
    print(f"json: {args.json}")
    return 0 if proc.returncode == 0 and not missing else 1


if __name__ == "__main__":
    sys.exit(main())
