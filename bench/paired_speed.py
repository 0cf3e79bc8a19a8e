#!/usr/bin/env python3
"""Which of two checkouts runs the main job's landing faster: interleaved pairs, paired ratios.

    python bench/paired_speed.py --a /path/to/old/checkout --b . --pairs 8 --json out/paired_speed.json

On a shared 2-core machine the speed changes 2x within minutes (bench/sim_speed.py's
physics figure went 52,000-110,000 steps/s in one day), so a figure of one run compares with
nothing. Here each pair runs the same landing (bench/sim_speed.py's (b) figure: the main job,
four nodes, no recording; ``--record``: (c)) once in each checkout, back to back, in an order
that alternates from pair to pair; the ratio b / a of each pair's real-time factor and of each
process's CPU per simulated second is taken within the pair, and the table gives the median
of the ratios with a bootstrap 95 % interval and how many pairs favour b. Each checkout runs
through its own ``./dev exec`` (it builds there if needed, so run ``./dev land`` in each once
first to keep the build out of the first pair).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
from pathlib import Path

import numpy as np

RUNNER = r"""
import json, sys
sys.path.insert(0, "bench")
import sim_speed
r = sim_speed.bench_full_loop(record={record}, time_limit_s={limit})
print("PAIRED_RESULT " + json.dumps({{"rtf": r.get("realtime_factor"), "cpu": r.get("cpu_s_per_sim_s", {{}}),
                                      "error": r.get("error")}}))
"""


def run_once(checkout: Path, record: bool, limit_s: float, timeout_s: float) -> dict:
    code = RUNNER.format(record=record, limit=limit_s)
    try:
        out = subprocess.run(["./dev", "exec", "python", "-c", code], cwd=checkout, capture_output=True,
                             text=True, timeout=timeout_s).stdout
    except subprocess.TimeoutExpired:
        return {"error": f"no result within {timeout_s} s"}
    line = next((ln for ln in out.splitlines() if ln.startswith("PAIRED_RESULT ")), None)
    if line is None:
        return {"error": "no result line:\n" + out[-1500:]}
    return json.loads(line[len("PAIRED_RESULT "):])


def median_ci(ratios: list[float], rng: np.random.Generator,
              n_boot: int = 2000) -> tuple[float, float, float]:
    """Median of ``ratios`` and a percentile-bootstrap 95 % interval of it."""
    r = np.asarray(ratios)
    boots = np.median(rng.choice(r, size=(n_boot, len(r)), replace=True), axis=1)
    return float(np.median(r)), float(np.percentile(boots, 2.5)), float(np.percentile(boots, 97.5))


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--a", type=Path, required=True, help="the reference checkout")
    parser.add_argument("--b", type=Path, default=Path("."), help="the checkout compared with it")
    parser.add_argument("--pairs", type=int, default=8)
    parser.add_argument("--record", action="store_true", help="(c): with the recorder")
    parser.add_argument("--landing-time-limit", type=float, default=20.0, help="sim s per landing")
    parser.add_argument("--timeout-s", type=float, default=300.0, help="wall s per landing")
    parser.add_argument("--json", type=Path, default=Path("out/paired_speed.json"))
    args = parser.parse_args(argv)
    if args.pairs < 1:
        parser.error("--pairs must be >= 1")
    for side in (args.a, args.b):
        if not (side / "dev").is_file():
            parser.error(f"{side}: no ./dev there (not a checkout of this workspace)")
    pairs = []
    for i in range(args.pairs):
        order = ("a", "b") if i % 2 == 0 else ("b", "a")
        pair = {}
        for side in order:
            pair[side] = run_once(getattr(args, side), args.record, args.landing_time_limit, args.timeout_s)
            r = pair[side]
            print(f"pair {i + 1}/{args.pairs} {side}: " + (f"real-time factor {r['rtf']:.3f}" if r.get("rtf")
                                                             else f"error {r.get('error')}"), flush=True)
        pairs.append(pair)
    ok = [p for p in pairs if p["a"].get("rtf") and p["b"].get("rtf")]
    rng = np.random.default_rng(0)
    rows = []
    if ok:
        ratios = [p["b"]["rtf"] / p["a"]["rtf"] for p in ok]
        rows.append(("real-time factor", ratios, statistics.median(p["a"]["rtf"] for p in ok),
                     statistics.median(p["b"]["rtf"] for p in ok)))
        for name in sorted(set(ok[0]["a"]["cpu"]) & set(ok[0]["b"]["cpu"])):
            both = [p for p in ok if p["a"]["cpu"].get(name) and p["b"]["cpu"].get(name)]
            if both:
                ratios = [p["b"]["cpu"][name] / p["a"]["cpu"][name] for p in both]
                rows.append((f"CPU s per sim s: {name}", ratios,
                             statistics.median(p["a"]["cpu"][name] for p in both),
                             statistics.median(p["b"]["cpu"][name] for p in both)))
    figure = "(c) with the recorder" if args.record else "(b) four nodes"
    print(f"\n{len(ok)} of {args.pairs} pairs complete; {figure}; a = {args.a}, b = {args.b}\n")
    print("| figure | a (median) | b (median) | b / a per pair: median [95 % CI] | pairs b better |")
    print("|---|---|---|---|---|")
    table = []
    for name, ratios, med_a, med_b in rows:
        med, lo, hi = median_ci(ratios, rng)
        better = sum(r > 1.0 for r in ratios) if name == "real-time factor" else sum(r < 1.0 for r in ratios)
        print(f"| {name} | {med_a:.3f} | {med_b:.3f} | {med:.2f} [{lo:.2f}, {hi:.2f}] "
              f"| {better} of {len(ratios)} |")
        table.append({"figure": name, "a_median": med_a, "b_median": med_b, "ratio_median": med,
                      "ratio_ci95": [lo, hi], "pairs_b_better": better, "pairs": len(ratios)})
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps({"a": str(args.a), "b": str(args.b), "record": args.record,
                                     "pairs": pairs, "table": table}, indent=1))
    print(f"\njson: {args.json}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
