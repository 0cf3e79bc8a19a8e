#!/usr/bin/env python3
"""The landing campaign (README table): a thin caller of precland_bringup.campaign.

    ./dev exec python bench/campaign.py --json out/campaign.json
    ./dev exec python bench/campaign.py --json out/quick.json --quick

Same as `ros2 run precland_bringup campaign ...` on an installed workspace.
"""

import sys

from precland_bringup.campaign import main

if __name__ == "__main__":
    sys.exit(main())
