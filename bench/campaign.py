#!/usr/bin/env python3
"""The landing campaign (README table): a thin caller of precland_bringup.campaign.

    ./dev exec python bench/campaign.py --json out/campaign.json            # evaluation seeds 5000-5199
    ./dev exec python bench/campaign.py --json out/quick.json --quick       # seeds 5000-5011, 2 m/s
    ./dev exec python bench/campaign.py --json out/c.json --scheduler tcp://HOST:8786
    ./dev exec python bench/campaign.py --replay out/campaign.landings.jsonl:17

Same as `ros2 run precland_bringup campaign ...` on an installed workspace.
"""

import sys

from precland_bringup.campaign import main

if __name__ == "__main__":
    sys.exit(main())
