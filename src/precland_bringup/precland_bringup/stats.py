"""Statistics of a campaign row: what a reviewer needs to believe a landing figure (no ROS).

Every figure comes with its uncertainty and counts every landing:

* success rate with its Wilson score 95 % interval (right at 0 % and 100 %, where the
  normal approximation gives a zero-width interval);
* mean, median and p95 planar error over every touchdown (a touchdown on the ground or a
  tip-over counts with its distance from the platform centre), each with a percentile
  bootstrap 95 % interval (resampling landings, a fixed generator seed so a table is
  reproducible);
* the "error including failures": every landing counts, a failed one as its touchdown distance
  or, with no touchdown at all, as the platform's half-diagonal (the least a miss can be);
* failures by kind, with the seeds, so each one can be replayed;
* the command-quality columns (precland_bringup.quality.EFFORT_KEYS) and the first contact's
  vertical speed (``touchdown_speed_mps``): mean and worst landing.
"""

from __future__ import annotations

import math

import numpy as np

from precland_bringup.quality import EFFORT_KEYS

BOOTSTRAP_RESAMPLES = 2000


def wilson(k: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of a success rate k/n (nan, nan for n = 0)."""
    if n == 0:
        return (float("nan"), float("nan"))
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (max(0.0, centre - half), min(1.0, centre + half))


def bootstrap_ci(x, statistic=np.mean, resamples: int = BOOTSTRAP_RESAMPLES,
                 seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap 95 % interval of ``statistic`` (applied along axis 1) over x."""
    x = np.asarray(x, dtype=float)
    if len(x) < 2:
        return (float("nan"), float("nan"))
    rng = np.random.default_rng(seed)
    values = statistic(rng.choice(x, size=(resamples, len(x))), axis=1)
    lo, hi = np.percentile(values, [2.5, 97.5])
    return (float(lo), float(hi))


def p95(x, axis=None):
    return np.percentile(x, 95, axis=axis)


def failure_kind(reason: str) -> str:
    """'crash: tipped over' -> 'crash'; a reason without a colon is its own kind."""
    return reason.split(":")[0].strip()


def error_including_failures_m(record: dict, half_diagonal_m: float) -> float:
    """A landing's error for the all-landings figure: its touchdown's planar distance from the
    platform centre (a failed landing's too), or the platform half-diagonal with no touchdown."""
    err = record.get("planar_error_m")
    return float(half_diagonal_m if err is None else err)


def _figure(values: np.ndarray, statistic) -> dict:
    if len(values) == 0:
        return {"value": None, "ci95": (None, None)}
    return {"value": float(statistic(values)), "ci95": bootstrap_ci(values, statistic)}


def summarise(records: list[dict], half_diagonal_m: float) -> dict:
    """One campaign row from its landing records (precland_bringup.campaign record fields)."""
    n = len(records)
    ok = [r for r in records if r["success"]]
    touchdowns = np.array([r["planar_error_m"] for r in records if r.get("planar_error_m") is not None],
                          dtype=float)
    success_errors = np.array([r["planar_error_m"] for r in ok], dtype=float)
    all_landings = np.array([error_including_failures_m(r, half_diagonal_m) for r in records], dtype=float)
    times = np.array([r["time_to_land_s"] for r in ok if r.get("time_to_land_s") is not None], dtype=float)
    failures: dict[str, list[int]] = {}
    for r in records:
        if not r["success"]:
            failures.setdefault(failure_kind(r["reason"]), []).append(r["seed"])
    row = {
        "n": n,
        "successes": len(ok),
        "success_rate": len(ok) / n if n else None,
        "success_ci95": wilson(len(ok), n),
        "failures": {kind: sorted(seeds) for kind, seeds in sorted(failures.items())},
        "n_touchdowns": int(len(touchdowns)),
        "mean_error_m": _figure(touchdowns, np.mean),
        "median_error_m": _figure(touchdowns, np.median),
        "p95_error_m": _figure(touchdowns, p95),
        "mean_error_successes_m": _figure(success_errors, np.mean),
        "mean_error_including_failures_m": _figure(all_landings, np.mean),
        "half_diagonal_m": float(half_diagonal_m),
        "mean_time_to_land_s": float(times.mean()) if len(times) else None,
    }
    for key in (*EFFORT_KEYS, "touchdown_speed_mps"):
        v = np.array([r[key] for r in records if r.get(key) is not None], dtype=float)
        v = v[np.isfinite(v)]
        row[f"{key}_mean"] = float(v.mean()) if len(v) else None
        row[f"{key}_max"] = float(v.max()) if len(v) else None
    return row
