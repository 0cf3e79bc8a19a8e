#!/usr/bin/env python3
"""`./dev land`: the main job.

Until the end-to-end landing on the rover lands (issue 6), the main job is
the paper's Section IV-A simulation: DOB controller and PID baseline on the
rigid-body plant, writing Fig. 6-8 and the metrics table.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import dob_paper_sim


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", type=Path, default=Path("out/paper_sim"),
                        help="folder for the report (default out/paper_sim)")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args(argv)
    print("Section IV-A: DOB vs PID on the rigid-body plant (eq. (28) disturbance, eq. (29) setpoints)")
    code = dob_paper_sim.main(["--json", str(args.out / "dob_paper_sim.json"),
                               "--figures", str(args.out), "--seed", str(args.seed)])
    print(f"report: {args.out}/")
    return code


if __name__ == "__main__":
    sys.exit(main())
