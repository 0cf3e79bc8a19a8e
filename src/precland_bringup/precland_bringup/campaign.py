"""Landing campaign: many randomized landings, as Dask tasks, with honest statistics.

    ros2 run precland_bringup campaign --json out/campaign.json           # the README table
    ./dev exec python bench/campaign.py --json out/campaign.json          # the same, from this checkout
    ./dev exec python bench/campaign.py --json out/quick.json --quick     # 12 seeds, 2 m/s, a few minutes
    ./dev exec python bench/campaign.py --json out/c.json --scheduler tcp://HOST:8786   # on a cluster
    ./dev exec python bench/campaign.py --replay out/campaign.landings.jsonl:17 [--multi-process]

Each landing is the simulator, tracker, planner and DOB controller cores in one process
(precland_bringup.closed_loop) with the parameters of config/*.yaml, as the nodes fly them. Per
landing a seeded generator draws (:func:`randomized`): the rover's path (straight legs joined by
20-60 deg turns, speed +-10 % around the row's speed), wind (mean 0-4 m/s from any direction,
turbulence and gusts), sensor noise (x0.5-1.5 on the state estimate and camera), and the start
(4-10 m behind and up to 3 m beside the rover). Landing ``seed`` is the same draw in every row, so
all compared rows fly identical landings.

Seeds are split once (:data:`TUNING_SEEDS`, :data:`EVALUATION_SEEDS`): tuning (precland_bringup.tune)
runs only on tuning seeds and refuses evaluation seeds; the README table is seeds 5000-5199.

Landings run as tasks of a ``dask.distributed`` cluster: by default a ``LocalCluster`` with one
single-threaded worker process per core (nothing to start), with ``--scheduler`` an existing
cluster (workers must run this workspace: start them inside ``./dev exec``). Every landing's
record is appended to the landings file (JSON lines) as it completes: scenario, seed, parameters
hash, code version, outcome, error and command quality. A rerun with the same file skips the
landings it already holds for the same code and parameters (resume); ``--replay FILE:INDEX`` flies
record INDEX again and says whether it came out bit for bit the same.

A landing succeeds when the vehicle touches down on the platform, upright, without a crash, and
the planner reaches DONE within the time limit.
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import functools
import hashlib
import json
import math
import multiprocessing as mp
import os
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from precland_common.core.validation import ParameterError

from precland_bringup import stats
from precland_bringup.closed_loop import fly
from precland_bringup.quality import EFFORT_KEYS
from precland_bringup.scenario import (
    CONDITION_OPTIONS,
    NODES,
    PROFILES,
    LandingScenario,
    add_condition_arguments,
    conditions_from_args,
    load_overlay,
    workspace_config_dir,
)

# Seed split, [first, last + 1): decided once (issue 14). Everything tuned before the split was
# tuned on seeds below 5000 (the planner on 0-199, the tracker on 0-147, the profile's models on
# 1000-1011), so the evaluation seeds are held out from every tuning so far.
TUNING_SEEDS = (0, 5000)
EVALUATION_SEEDS = (5000, 10000)
README_SEEDS = (5000, 5200)  # the README's campaign table
QUICK_SEEDS = (5000, 5012)

# The README table: every row on the same seeds and speeds.
DEFAULT_ROWS = ("improved/dob/reality", "improved/dob/ideal", "paper/dob/reality", "improved/pid/reality")
DEFAULT_SPEEDS = (2.0, 5.0)

# What a replay must reproduce exactly (everything of a record but its wall time and provenance).
OUTCOME_KEYS = ("success", "reason", "planar_error_m", "x_error_m", "y_error_m", "time_to_land_s",
                "touchdown_surface", "crashed", "final_phase", "t_end_s", "rover_turning_at_touchdown",
                "touchdown_speed_mps", "contacts", *EFFORT_KEYS)


def randomized(seed: int, speed_mps: float, planner_mode: str, controller: str,
               profile: str = "reality") -> LandingScenario:
    rng = np.random.default_rng([seed, 7])
    return LandingScenario(
        profile=profile,
        rover_speed_mps=speed_mps,
        wind=True,
        wind_mean_mps=float(rng.uniform(0.0, 4.0)),
        wind_direction_deg=float(rng.uniform(0.0, 360.0)),
        noise_scale=float(rng.uniform(0.5, 1.5)),
        seed=int(seed),
        initial_x_m=float(-rng.uniform(4.0, 10.0)),
        initial_y_m=float(rng.uniform(-3.0, 3.0)),
        planner_mode=planner_mode,
        controller=controller,
    )


# Row fields that are LandingScenario fields of the same name: issue 17's harder conditions.
CONDITIONS = tuple(CONDITION_OPTIONS)


@dataclass(frozen=True)
class Row:
    """One configuration of a campaign table: what is compared; the seeds are the campaign's."""

    speed_mps: float = 2.0
    planner_mode: str = "improved"
    controller: str = "dob"
    profile: str = "reality"
    # Parameters on top of config/*.yaml, ((node, name, value), ...): a tuned overlay, a trial.
    overlay: tuple = ()
    label: str = ""  # names the overlay in the table ("tuned", "trial 12")
    time_limit_s: float = 90.0
    # CONDITIONS (None: config/rover_sim.yaml and the profile), the same for every seed.
    gust_peak_mps: float | None = None
    gust_rate_per_s: float | None = None
    camera_latency_s: float | None = None
    state_latency_s: float | None = None

    @property
    def name(self) -> str:
        label = f" {self.label}" if self.label else ""
        return (f"{self.speed_mps:g} m/s {self.planner_mode}/{self.controller}/{self.profile}"
                f"{self.conditions_name}{label}")

    @property
    def conditions_name(self) -> str:
        """' gusts 8 m/s at 0.2/s, camera 60 ms, state 20 ms' (the set conditions), else ''."""
        parts = []
        if self.gust_peak_mps is not None or self.gust_rate_per_s is not None:
            peak = "" if self.gust_peak_mps is None else f" {self.gust_peak_mps:g} m/s"
            rate = "" if self.gust_rate_per_s is None else f" at {self.gust_rate_per_s:g}/s"
            parts.append(f"gusts{peak}{rate}")
        if self.camera_latency_s is not None:
            parts.append(f"camera {1000 * self.camera_latency_s:g} ms")
        if self.state_latency_s is not None:
            parts.append(f"state {1000 * self.state_latency_s:g} ms")
        return (" " + ", ".join(parts)) if parts else ""

    def conditions(self) -> dict:
        return {name: getattr(self, name) for name in CONDITIONS}

    def extra(self) -> dict:
        out: dict = {}
        for node, name, value in self.overlay:
            out.setdefault(node, {})[name] = value
        return out

    def scenario(self, seed: int) -> LandingScenario:
        scn = randomized(seed, self.speed_mps, self.planner_mode, self.controller, self.profile)
        return dataclasses.replace(scn, extra=self.extra(), time_limit_s=self.time_limit_s,
                                   **self.conditions())

    def as_dict(self) -> dict:
        return {**dataclasses.asdict(self), "overlay": [list(item) for item in self.overlay]}

    @classmethod
    def from_dict(cls, d: dict) -> Row:
        return cls(**{**d, "overlay": tuple(tuple(item) for item in d.get("overlay", ()))})

    @classmethod
    def parse(cls, spec: str, speed_mps: float, **kwargs) -> Row:
        """'improved/dob/reality' (planner mode / controller / profile)."""
        parts = spec.split("/")
        if len(parts) != 3 or parts[0] not in ("paper", "improved") or parts[1] not in ("dob", "pid") \
                or parts[2] not in PROFILES:
            raise ValueError(f"row {spec!r}: expected planner/controller/profile, e.g. improved/dob/reality "
                             f"(planner paper|improved, controller dob|pid, profile {'|'.join(PROFILES)})")
        return cls(speed_mps=speed_mps, planner_mode=parts[0], controller=parts[1], profile=parts[2],
                   **kwargs)


def overlay_from_file(path: Path) -> tuple:
    """((node, name, value), ...) of a parameter overlay file (scenario.load_overlay)."""
    return tuple((node, name, value) for node, values in load_overlay(path).items()
                 for name, value in sorted(values.items()))


def params_hash(row: Row) -> str:
    """Hash of every parameter a row's landings fly with, before the per-landing draws: config/*.yaml,
    the profile, planner mode, controller, speed, conditions and overlay. Changes with any of them."""
    base = LandingScenario(rover_speed_mps=row.speed_mps, planner_mode=row.planner_mode,
                           controller=row.controller, profile=row.profile, extra=row.extra(),
                           time_limit_s=row.time_limit_s, **row.conditions())
    values = {node: base.node_values(node) for node in NODES}
    return hashlib.sha256(json.dumps(values, sort_keys=True, default=str).encode()).hexdigest()[:16]


@functools.cache
def code_version() -> str:
    """The commit the flying code is at, '+dirty.<hash of the diff>' when src/, config/ or bench/
    differ from it, Markdown aside (so a resume never mixes two versions of the code); 'unknown'
    outside a checkout."""
    config = workspace_config_dir()
    if config is None:
        return "unknown"
    root = str(config.parent)

    def git(*args) -> str:
        return subprocess.run(["git", "-C", root, *args], capture_output=True, text=True, check=False).stdout

    commit = git("rev-parse", "--short=12", "HEAD").strip()
    if not commit:
        return "unknown"
    # Documentation does not fly: a README edit leaves the records of a commit reusable.
    diff = git("diff", "HEAD", "--", "src", "config", "bench", ":(exclude)*.md")
    untracked = git("ls-files", "--others", "--exclude-standard", "--", "src", "config", ":(exclude)*.md")
    if diff or untracked:
        digest = hashlib.sha256((diff + untracked).encode()).hexdigest()[:8]
        return f"{commit}+dirty.{digest}"
    return commit


def scenario_dict(scn: LandingScenario) -> dict:
    return json.loads(json.dumps(dataclasses.asdict(scn)))


def scenario_from_dict(d: dict) -> LandingScenario:
    return LandingScenario(**{**d, "occlusion_s": tuple(d.get("occlusion_s", ()))})


def fly_record(job: dict) -> dict:
    """One landing (a Dask task): job {"row": Row.as_dict(), "seed": int} -> its record."""
    row = Row.from_dict(job["row"])
    scn = row.scenario(int(job["seed"]))
    record = {"row": row.name, "seed": int(job["seed"]), "row_config": row.as_dict(),
              "scenario": scenario_dict(scn), "params_hash": params_hash(row), "code": code_version()}
    return {**record, **fly_scenario(scn)}


def fly_scenario(scn: LandingScenario) -> dict:
    """The outcome fields of a record (OUTCOME_KEYS, wall_time_s)."""
    t0 = time.perf_counter()
    try:
        out = fly(scn).as_dict()
    except Exception as exc:  # a bug must show in the table, not kill the campaign
        out = {"success": False, "reason": f"exception: {exc!r}", "final_phase": None, "t_end_s": None,
               "effort": {}}
    effort = out.pop("effort", {}) or {}
    result = {k: out.get(k) for k in OUTCOME_KEYS if k not in EFFORT_KEYS}
    result.update({k: effort.get(k) for k in EFFORT_KEYS})
    result["wall_time_s"] = time.perf_counter() - t0
    # What the file will hold (tuples -> lists), with nan as null: strict JSON for any reader.
    return json.loads(json.dumps({k: None if isinstance(v, float) and not math.isfinite(v) else v
                                  for k, v in result.items()}))


# -- executors: where the landings fly -------------------------------------------------------------

def cpu_count() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:
        return os.cpu_count() or 1


@contextlib.contextmanager
def dask_client(scheduler: str | None = None, workers: int | None = None):
    """A dask.distributed Client: on ``scheduler`` (tcp://HOST:8786) if given, else on a LocalCluster
    of ``workers`` single-threaded worker processes (a landing is pure Python: one per core)."""
    import logging

    import dask
    from dask.distributed import Client, LocalCluster

    if scheduler:
        with Client(scheduler) as client:
            yield client
        return
    # The workers' statistical profiler samples every thread's stack each 10 ms, holding the GIL
    # the landing needs: 18 % more wall time than a plain pool on the scale benchmark, 4 % less
    # without it. A hand-started worker needs DASK_DISTRIBUTED__WORKER__PROFILE__ENABLED=False.
    with dask.config.set({"distributed.worker.profile.enabled": False}), \
            LocalCluster(n_workers=workers or cpu_count(), threads_per_worker=1, processes=True,
                         dashboard_address=None, silence_logs=logging.ERROR) as cluster, \
            Client(cluster) as client:
        yield client


def run_jobs(jobs: list[dict], executor: str = "dask", workers: int | None = None,
             scheduler: str | None = None, client=None):
    """Yield each job's record as it completes. executor: 'dask' (default; on ``client`` if given,
    else a client of :func:`dask_client`), 'pool' (a plain multiprocessing pool, for the scale
    benchmark's comparison) or 'serial' (this process)."""
    if not jobs:
        return
    if executor == "serial":
        for job in jobs:
            yield fly_record(job)
    elif executor == "pool":
        with mp.get_context("fork").Pool(workers or cpu_count()) as pool:
            yield from pool.imap_unordered(fly_record, jobs, chunksize=1)
    elif executor == "dask":
        from dask.distributed import as_completed

        with contextlib.ExitStack() as stack:
            if client is None:
                client = stack.enter_context(dask_client(scheduler, workers))
            futures = [client.submit(fly_record, job, pure=False) for job in jobs]
            for future in as_completed(futures):
                yield future.result()
                future.release()
    else:
        raise ValueError(f"executor must be dask, pool or serial, got {executor!r}")


class Progress:
    """landings done/total, rate and ETA on stderr (one line, rewritten)."""

    def __init__(self, total: int, skipped: int = 0, stream=sys.stderr):
        self.total, self.skipped, self.done, self.stream = total, skipped, 0, stream
        self.t0 = time.monotonic()
        self.show()

    def step(self) -> None:
        self.done += 1
        self.show()

    def show(self) -> None:
        elapsed = time.monotonic() - self.t0
        rate = self.done / elapsed * 60.0 if elapsed > 0 and self.done else math.nan
        eta = (self.total - self.done) / rate * 60.0 if rate == rate and rate > 0 else math.nan
        frac = self.done / self.total if self.total else 1.0
        bar = "#" * int(30 * frac) + "-" * (30 - int(30 * frac))
        skipped = f" (+{self.skipped} from the file)" if self.skipped else ""
        self.stream.write(f"\r[{bar}] {self.done}/{self.total} landings{skipped}, {rate:.1f}/min, "
                          f"{elapsed:.0f} s, eta {eta:.0f} s ")
        self.stream.flush()

    def close(self) -> None:
        self.stream.write("\n")
        self.stream.flush()


# -- the campaign: jobs, resume, rows ---------------------------------------------------------------

def read_records(path: Path) -> list[dict]:
    if not path.exists():
        return []
    out = []
    for n, line in enumerate(path.read_text().splitlines()):
        if line.strip():
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:  # a line cut by a kill: its landing flies again
                print(f"campaign: {path}:{n}: not a record (cut short?), ignored", file=sys.stderr)
    return out


@dataclass
class CampaignResult:
    records: dict  # row name -> records of the row's seeds (this code and parameters), by seed
    flown: int  # landings flown by this call (the rest came from the file)
    foreign: list  # records a worker flew with other parameters or code than this checkout's
    wall_s: float


def run_campaign(rows: list[Row], seeds: range, landings_path: Path, executor: str = "dask",
                 workers: int | None = None, scheduler: str | None = None, progress: bool = True,
                 client=None) -> CampaignResult:
    """Fly every (row, seed) not yet in ``landings_path`` for this code and parameters, appending
    each record as it completes; return the row's records."""
    code = code_version()
    expected = {row.name: params_hash(row) for row in rows}
    if len(expected) != len(rows):
        raise ValueError(f"two rows with one name: {[r.name for r in rows]}")
    wanted = {(row.name, seed) for row in rows for seed in seeds}
    held: dict = {}
    for rec in read_records(landings_path):
        key = (rec.get("row"), rec.get("seed"))
        if key in wanted and rec.get("params_hash") == expected[key[0]] and rec.get("code") == code:
            held[key] = rec
    jobs = [{"row": row.as_dict(), "seed": int(seed)} for row in rows for seed in seeds
            if (row.name, seed) not in held]
    landings_path.parent.mkdir(parents=True, exist_ok=True)
    bar = Progress(len(jobs), skipped=len(held)) if progress else None
    t0 = time.monotonic()
    foreign = []
    with open(landings_path, "a") as sink:
        for rec in run_jobs(jobs, executor, workers, scheduler, client):
            sink.write(json.dumps(rec) + "\n")
            sink.flush()
            if rec["params_hash"] != expected[rec["row"]] or rec["code"] != code:
                foreign.append(rec)  # a worker with another checkout: never mixed into a row
            else:
                held[(rec["row"], rec["seed"])] = rec
            if bar is not None:
                bar.step()
    if bar is not None:
        bar.close()
    by_row = {row.name: [held[(row.name, s)] for s in seeds if (row.name, s) in held] for row in rows}
    return CampaignResult(by_row, len(jobs), foreign, time.monotonic() - t0)


def half_diagonal_m(row: Row) -> float:
    sim = row.scenario(0).node_values("rover_sim")
    return 0.5 * math.hypot(float(sim["rover.platform_length_m"]), float(sim["rover.platform_width_m"]))


def summary_rows(rows: list[Row], result: CampaignResult) -> list[dict]:
    return [{"row": row.name, **row.as_dict(), "params_hash": params_hash(row),
             **stats.summarise(result.records[row.name], half_diagonal_m(row))} for row in rows]


def print_table(summary: list[dict], stream=sys.stdout) -> None:
    def cm(fig):
        v, (lo, hi) = fig["value"], fig["ci95"]
        if v is None:
            return "-"
        interval = "" if lo is None or not math.isfinite(lo) else f" [{100 * lo:.1f}, {100 * hi:.1f}]"
        return f"{100 * v:.1f}{interval}"

    def num(v, fmt=".2f"):
        return "-" if v is None or not math.isfinite(v) else format(v, fmt)

    print("| row | n | success [95 % CI] | failures (seeds) | mean error (cm) [95 % CI] | median (cm) "
          "| p95 (cm) | incl. failures (cm) | time to land (s) | u1 > 5 Hz RMS (N) | u1 TV (N/s) "
          "| torque > 5 Hz RMS (N m) | att. sp TV (deg/s) | att. sp peak rate (deg/s) "
          "| att. sp max step (deg/10 ms), mean / worst | peak tilt (deg), mean / worst "
          "| touchdown speed (m/s), mean / worst |", file=stream)
    print("|---" * 17 + "|", file=stream)
    for r in summary:
        lo, hi = r["success_ci95"]
        rate = ("-" if r["success_rate"] is None
                else f"{100 * r['success_rate']:.1f} % [{100 * lo:.0f}, {100 * hi:.0f}]")
        fails = "; ".join(f"{k} {len(v)} ({', '.join(map(str, v[:6]))}{', ...' if len(v) > 6 else ''})"
                          for k, v in r["failures"].items()) or "-"
        print(f"| {r['row']} | {r['n']} | {rate} | {fails} | {cm(r['mean_error_m'])} "
              f"| {cm(r['median_error_m'])} "
              f"| {cm(r['p95_error_m'])} | {cm(r['mean_error_including_failures_m'])} "
              f"| {num(r['mean_time_to_land_s'], '.1f')} | {num(r['u1_hf_rms_n_mean'])} "
              f"| {num(r['u1_tv_n_per_s_mean'], '.0f')} | {num(r['torque_hf_rms_nm_mean'], '.3f')} "
              f"| {num(r['att_sp_tv_deg_per_s_mean'], '.0f')} "
              f"| {num(r['att_sp_peak_rate_deg_per_s_mean'], '.0f')} "
              f"| {num(r['att_sp_max_step_deg_mean'], '.1f')} / {num(r['att_sp_max_step_deg_max'], '.1f')} "
              f"| {num(r['peak_tilt_deg_mean'], '.1f')} / {num(r['peak_tilt_deg_max'], '.1f')} "
              f"| {num(r['touchdown_speed_mps_mean'])} / {num(r['touchdown_speed_mps_max'])} |",
              file=stream)


# -- replay -----------------------------------------------------------------------------------------

def replay(path: Path, index: int, multi_process: bool = False, out: Path = Path("out/replay")) -> dict:
    """Fly record ``index`` (0-based, in file order) of a landings file again. In-process: its
    outcome must equal the record's bit for bit. Returns {"record", "replayed", "differences"}."""
    records = read_records(path)
    if not 0 <= index < len(records):
        raise IndexError(f"{path}: {len(records)} records, no index {index}")
    rec = records[index]
    scn = scenario_from_dict(rec["scenario"])
    if multi_process:
        from precland_bringup.landing_run import LandingRun

        result = LandingRun(scn, out).run()
        replayed = {k: result.row.get(k) for k in ("planar_error_m", "x_error_m", "y_error_m",
                                                    "time_to_land_s")}
        replayed["success"] = result.success
        replayed.update({k: (result.row.get("effort") or {}).get(k) for k in EFFORT_KEYS})
    else:
        replayed = fly_scenario(scn)
    differences = {k: (rec.get(k), replayed.get(k)) for k in replayed
                   if k != "wall_time_s" and json.dumps(rec.get(k)) != json.dumps(replayed.get(k))}
    return {"record": rec, "replayed": replayed, "differences": differences}


# -- command line -------------------------------------------------------------------------------------

def parse_seeds(spec: str) -> range:
    """'5000-5199' (inclusive) -> range(5000, 5200)."""
    try:
        lo, hi = (int(v) for v in spec.split("-"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"--seeds: expected FIRST-LAST, e.g. 5000-5199, got {spec!r}") from None
    if hi < lo or lo < 0:
        raise argparse.ArgumentTypeError(f"--seeds: {spec!r} is empty or negative")
    return range(lo, hi + 1)


def overlaps(seeds: range, split: tuple) -> bool:
    return seeds.start < split[1] and split[0] < seeds.stop


def add_cluster_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--workers", type=int, default=None, help="local worker processes (default: one per core)")
    p.add_argument("--scheduler", default=None,
                   help="an existing Dask scheduler (tcp://HOST:8786) instead of a local cluster")
    p.add_argument("--executor", choices=("dask", "pool", "serial"), default="dask",
                   help="dask (default); pool: a plain process pool; serial: this process")


def build_rows(args) -> list[Row]:
    overlay = overlay_from_file(args.params_file) if args.params_file else ()
    label = args.label if args.label is not None else (args.params_file.stem if args.params_file else "")
    common = {"time_limit_s": args.time_limit, **conditions_from_args(args)}
    rows = []
    for speed in args.speeds:
        for spec in args.rows:
            if args.params_file and args.with_baseline:
                rows.append(Row.parse(spec, speed, **common))
            rows.append(Row.parse(spec, speed, overlay=overlay, label=label, **common))
    for row in rows:
        row.scenario(0)  # a condition or speed out of range: refused here, not in every landing
    return rows


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--json", type=Path, help="output: one row per configuration, with its statistics")
    p.add_argument("--landings", type=Path, default=None,
                   help="the per-landing records, JSON lines (default: next to --json, .landings.jsonl); "
                        "an existing file is resumed")
    p.add_argument("--quick", action="store_true",
                   help=f"seeds {QUICK_SEEDS[0]}-{QUICK_SEEDS[1] - 1} at 2 m/s (a few minutes)")
    p.add_argument("--seeds", type=parse_seeds, default=None,
                   help=f"FIRST-LAST (default {README_SEEDS[0]}-{README_SEEDS[1] - 1}, evaluation seeds)")
    p.add_argument("--speeds", type=lambda s: tuple(float(v) for v in s.split(",")), default=None,
                   help="rover speeds, m/s (default 2,5)")
    p.add_argument("--rows", type=lambda s: tuple(s.split(",")), default=DEFAULT_ROWS,
                   help="planner/controller/profile, comma separated (default: %(default)s)")
    p.add_argument("--params-file", type=Path, default=None,
                   help="a parameter overlay (e.g. tune's output) on top of config/*.yaml for every row")
    p.add_argument("--with-baseline", action="store_true",
                   help="with --params-file: every row also without the overlay, on the same seeds")
    p.add_argument("--label", default=None, help="the overlay's name in the table (default: the file's stem)")
    p.add_argument("--time-limit", type=float, default=90.0, help="sim seconds per landing")
    add_condition_arguments(p, "every row: ")
    p.add_argument("--replay", default=None, metavar="FILE:INDEX",
                   help="fly one record of a landings file again and compare")
    p.add_argument("--multi-process", action="store_true",
                   help="with --replay: through the real nodes (landing_run), bag and report in --out")
    p.add_argument("--out", type=Path, default=Path("out/replay"), help="with --replay --multi-process")
    add_cluster_arguments(p)
    args = p.parse_args(argv)

    if args.replay:
        path, _, index = args.replay.rpartition(":")
        if not path or not index.isdigit():
            p.error("--replay: expected FILE:INDEX, e.g. out/campaign.landings.jsonl:17")
        try:
            r = replay(Path(path), int(index), args.multi_process, args.out)
        except (OSError, IndexError) as exc:
            print(f"campaign: {exc}", file=sys.stderr)
            return 2
        rec = r["record"]
        print(f"replay of {rec['row']} seed {rec['seed']} (recorded at {rec['code']}, now {code_version()}):")
        for k, v in r["replayed"].items():
            print(f"  {k}: {v}" + (f"   (record: {rec.get(k)})" if k in r["differences"] else ""))
        if args.multi_process:
            print("multi-process: the nodes' lockstep is not yet bit-exact (issue 12); compare the figures")
            return 0
        print("identical to the record" if not r["differences"] else f"DIFFERS in {sorted(r['differences'])}")
        return 0 if not r["differences"] else 1

    if args.json is None:
        p.error("--json is required (or --replay)")
    if args.with_baseline and not args.params_file:
        p.error("--with-baseline needs --params-file")
    seeds = args.seeds or (range(*QUICK_SEEDS) if args.quick else range(*README_SEEDS))
    args.speeds = args.speeds or ((2.0,) if args.quick else DEFAULT_SPEEDS)
    try:
        rows = build_rows(args)
    except ParameterError as exc:  # a speed or condition out of range
        print(f"campaign: {CONDITION_OPTIONS.get(exc.name, exc.name)} ({exc.name}): {exc.message}",
              file=sys.stderr)
        return 2
    except (ValueError, OSError) as exc:
        print(f"campaign: {exc}", file=sys.stderr)
        return 2
    landings = args.landings or args.json.with_suffix(".landings.jsonl")
    split = "evaluation" if not overlaps(seeds, TUNING_SEEDS) else (
        "tuning" if not overlaps(seeds, EVALUATION_SEEDS) else "mixed tuning and evaluation")
    where = args.scheduler or f"{args.executor}, {args.workers or cpu_count()} local workers"
    print(f"campaign: {len(rows)} rows x seeds {seeds.start}-{seeds.stop - 1} ({split} seeds), {where}; "
          f"landings: {landings}", file=sys.stderr)
    result = run_campaign(rows, seeds, landings, args.executor, args.workers, args.scheduler)
    summary = summary_rows(rows, result)
    flown_s = sum(r.get("wall_time_s") or 0.0 for recs in result.records.values() for r in recs)
    doc = {"code": code_version(), "seeds": [seeds.start, seeds.stop - 1], "seed_split": split,
           "executor": where, "landings_file": str(landings), "flown_now": result.flown,
           "wall_s": result.wall_s, "landing_wall_s_total": flown_s,
           "landings_per_minute": (60.0 * result.flown / result.wall_s
                                   if result.flown and result.wall_s else None),
           "rows": summary}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(doc, indent=1))
    print_table(summary)
    print(f"{sum(r['n'] for r in summary)} landings ({result.flown} flown now, {result.wall_s:.0f} s wall), "
          f"seeds {seeds.start}-{seeds.stop - 1} ({split}), code {code_version()}; json: {args.json}")
    if result.foreign:
        print(f"campaign: {len(result.foreign)} landings came back from workers with other parameters or "
              f"code (kept in the file, left out of the rows): start the workers from this checkout",
              file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
