#!/usr/bin/env python3
"""`./dev land`: the main job, one simulated landing on the moving rover.

Every node in its own process (precland_bringup.landing_run, what
`ros2 run precland_bringup landing_run` starts): the rover at 2 m/s with the
default wind (2 m/s mean, turbulence, gusts), the improved planner and the
DOB controller. Prints the landing error and where the bag, the plots and
the logs are. Any option of landing_run may be added, e.g.
`./dev land --speed 4 --planner-mode paper --out out/paper_4mps`.
"""

from __future__ import annotations

import sys

from precland_bringup.landing_run import main

if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
