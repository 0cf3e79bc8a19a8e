"""Tune planner, tracker and controller parameters with Optuna on tuning seeds.

    ros2 run precland_bringup tune --trials 40 --out out/tune/overlay.yaml
    ./dev exec python -m precland_bringup.tune --trials 40 --seeds 0-47 --out out/tune/overlay.yaml
    ./dev exec python -m precland_bringup.tune --storage postgresql://HOST/precland --scheduler tcp://HOST:8786

The search space and the score are declared in config/tuning.yaml (share/precland_bringup/config
when installed). A trial flies every tuning seed of ``--seeds`` with its parameters on top of
config/*.yaml, as campaign rows on the same Dask cluster (a LocalCluster by default, or
``--scheduler``); the first trial of a new study is the current configuration, so the study
starts from the defaults and shows what it gains over them. The study lives in Optuna storage
(SQLite file by default; an RDB URL lets many machines share one study) and resumes: ``--trials``
is the total the study should reach. The best trial is written as a ROS 2 parameter overlay
(`/**/<node>: ros__parameters:`), usable with ``campaign --params-file`` and, on a vehicle, as a
second ``--params-file`` of each node.

Evaluation seeds (precland_bringup.campaign.EVALUATION_SEEDS) are refused: a tuned figure is
only reported on seeds the tuning never saw.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import yaml

from precland_bringup import campaign, stats
from precland_bringup.scenario import NODES, LandingScenario, workspace_config_dir

_ELEMENT = re.compile(r"^(?P<name>[A-Za-z0-9_.]+)\[(?P<index>\d+)\]$")


def default_space_file() -> Path:
    base = workspace_config_dir()
    if base is not None:
        return base / "tuning.yaml"
    from ament_index_python.packages import get_package_share_directory

    return Path(get_package_share_directory("precland_bringup")) / "config" / "tuning.yaml"


@dataclass(frozen=True)
class Dimension:
    node: str
    name: str  # a parameter, or name[i]: element i of an array parameter
    low: float
    high: float
    log: bool = False

    @property
    def key(self) -> str:
        return f"{self.node}/{self.name}"


@dataclass(frozen=True)
class Score:
    u1_hf_rms_target_n: float = 1.5
    u1_weight_m_per_n: float = 0.05
    step_target_deg: float = 5.0
    step_weight_m_per_deg: float = 0.01
    # A landing bought by dropping onto the platform is no better landing: PX4's MPC_LAND_SPEED
    # and ArduPilot's LAND_SPEED default to 0.7 and 0.5 m/s.
    touchdown_speed_target_mps: float = 0.7
    touchdown_speed_weight_m_per_mps: float = 0.1

    def __call__(self, row: dict) -> float:
        """Lower is better; ``row``: stats.summarise of the trial's landings."""
        err = row["mean_error_including_failures_m"]["value"]
        u1 = row["u1_hf_rms_n_mean"] or 0.0
        step = row["att_sp_max_step_deg_mean"] or 0.0
        vz = row.get("touchdown_speed_mps_mean") or 0.0
        return float(err + self.u1_weight_m_per_n * max(0.0, u1 - self.u1_hf_rms_target_n)
                     + self.step_weight_m_per_deg * max(0.0, step - self.step_target_deg)
                     + self.touchdown_speed_weight_m_per_mps * max(0.0, vz - self.touchdown_speed_target_mps))


def load_space(path: Path) -> tuple[list[Dimension], Score]:
    """The dimensions and score of a tuning file; every name must be a parameter of its node's
    config (an array element within the array), every bound low < high (positive with log)."""
    doc = yaml.safe_load(Path(path).read_text()) or {}
    defaults = {node: LandingScenario().node_values(node) for node in NODES}
    dims = []
    for node, params in (doc.get("space") or {}).items():
        if node not in NODES:
            raise ValueError(f"{path}: space.{node}: not a node of the landing ({list(NODES)})")
        for name, bounds in params.items():
            where = f"{path}: space.{node}.{name}"
            match = _ELEMENT.match(name)
            base = match["name"] if match else name
            if base not in defaults[node]:
                raise ValueError(f"{where}: {node} has no parameter {base!r}")
            value = defaults[node][base]
            if match and not (isinstance(value, list) and int(match["index"]) < len(value)):
                raise ValueError(f"{where}: {base} is not an array with element {match['index']}")
            dim = Dimension(node, name, float(bounds["low"]), float(bounds["high"]),
                            bool(bounds.get("log", False)))
            if not dim.low < dim.high or (dim.log and dim.low <= 0.0):
                raise ValueError(f"{where}: needs low < high (and low > 0 with log), got {bounds}")
            dims.append(dim)
    if not dims:
        raise ValueError(f"{path}: an empty search space")
    score_doc = doc.get("score") or {}
    unknown = set(score_doc) - set(Score.__dataclass_fields__)
    if unknown:
        raise ValueError(f"{path}: score: unknown {sorted(unknown)}")
    return dims, Score(**{k: float(v) for k, v in score_doc.items()})


def default_values(dims: list[Dimension]) -> dict:
    """{dimension key: its current config value}: the study's first trial."""
    out = {}
    for d in dims:
        values = LandingScenario().node_values(d.node)
        match = _ELEMENT.match(d.name)
        out[d.key] = float(values[match["name"]][int(match["index"])] if match else values[d.name])
    return out


def overlay(dims: list[Dimension], values: dict) -> tuple:
    """((node, parameter, value), ...) of a trial: array elements folded into their whole array."""
    per_node: dict = {}
    for d in dims:
        match = _ELEMENT.match(d.name)
        node_values = per_node.setdefault(d.node, {})
        if match:
            name = match["name"]
            if name not in node_values:
                node_values[name] = [float(v) for v in LandingScenario().node_values(d.node)[name]]
            node_values[name][int(match["index"])] = float(values[d.key])
        else:
            node_values[d.name] = float(values[d.key])
    return tuple((node, name, value) for node, params in per_node.items()
                 for name, value in sorted(params.items()))


def write_overlay(path: Path, items: tuple, comment: str) -> None:
    """A ROS 2 parameter file: `/**/<node>: ros__parameters: {...}` (dotted names nested)."""
    doc: dict = {}
    for node, name, value in items:
        section = doc.setdefault(f"/**/{node}", {"ros__parameters": {}})["ros__parameters"]
        *parents, leaf = name.split(".")
        for part in parents:
            section = section.setdefault(part, {})
        section[leaf] = value
    path.parent.mkdir(parents=True, exist_ok=True)
    text = "".join(f"# {line}\n" for line in comment.splitlines())
    path.write_text(text + yaml.safe_dump(doc, sort_keys=True))


def trial_row(items: tuple, speed_mps: float, label: str, time_limit_s: float = 90.0) -> campaign.Row:
    return campaign.Row(speed_mps=speed_mps, overlay=items, label=label, time_limit_s=time_limit_s)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--space", type=Path, default=None,
                   help="search space and score (default config/tuning.yaml)")
    p.add_argument("--trials", type=int, default=40, help="trials the study should reach in total")
    p.add_argument("--seeds", type=campaign.parse_seeds, default=campaign.parse_seeds("0-47"),
                   help="tuning seeds, FIRST-LAST (default 0-47; evaluation seeds are refused)")
    p.add_argument("--speed", type=float, default=2.0, help="rover speed of the tuning landings (m/s)")
    p.add_argument("--time-limit", type=float, default=90.0, help="sim seconds per landing")
    p.add_argument("--storage", default=None,
                   help="Optuna storage URL (default sqlite:///<out dir>/study.db)")
    p.add_argument("--study", default="precland", help="study name in the storage")
    p.add_argument("--out", type=Path, default=Path("out/tune/overlay.yaml"), help="the best trial's overlay")
    p.add_argument("--sampler-seed", type=int, default=0)
    campaign.add_cluster_arguments(p)
    args = p.parse_args(argv)
    if campaign.overlaps(args.seeds, campaign.EVALUATION_SEEDS):
        p.error(f"--seeds {args.seeds.start}-{args.seeds.stop - 1} overlaps the evaluation seeds "
                f"{campaign.EVALUATION_SEEDS[0]}-{campaign.EVALUATION_SEEDS[1] - 1}: "
                "tune on tuning seeds only")
    if args.trials < 1:
        p.error("--trials must be >= 1")
    try:
        dims, score = load_space(args.space or default_space_file())
    except (OSError, ValueError, KeyError, TypeError, yaml.YAMLError) as exc:
        print(f"tune: {exc}", file=sys.stderr)
        return 2

    import optuna

    storage = args.storage or f"sqlite:///{(args.out.parent / 'study.db').resolve()}"
    args.out.parent.mkdir(parents=True, exist_ok=True)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(study_name=args.study, storage=storage, direction="minimize",
                                load_if_exists=True,
                                sampler=optuna.samplers.TPESampler(seed=args.sampler_seed))
    if not study.trials:
        study.enqueue_trial(default_values(dims))  # trial 0: the current configuration
    landings = args.out.parent / "landings.jsonl"
    todo = args.trials - len([t for t in study.trials if t.state.is_finished()])
    print(f"tune: {len(dims)} parameters, seeds {args.seeds.start}-{args.seeds.stop - 1} "
          f"at {args.speed} m/s, "
          f"{todo} trials to go of {args.trials}; study {args.study!r} in {storage}", file=sys.stderr)

    with contextlib.ExitStack() as stack:
        client = None
        if args.executor == "dask":
            client = stack.enter_context(campaign.dask_client(args.scheduler, args.workers))

        def objective(trial) -> float:
            values = {d.key: trial.suggest_float(d.key, d.low, d.high, log=d.log) for d in dims}
            row = trial_row(overlay(dims, values), args.speed, f"trial {trial.number}", args.time_limit)
            result = campaign.run_campaign([row], args.seeds, landings, args.executor, args.workers,
                                           args.scheduler, progress=False, client=client)
            summary = stats.summarise(result.records[row.name], campaign.half_diagonal_m(row))
            value = score(summary)
            for key in ("successes", "n"):
                trial.set_user_attr(key, summary[key])
            for key in ("mean_error_m", "mean_error_including_failures_m"):
                trial.set_user_attr(key, summary[key]["value"])
            for key in ("u1_hf_rms_n_mean", "att_sp_max_step_deg_mean", "touchdown_speed_mps_mean"):
                trial.set_user_attr(key, summary[key])  # the score's terms
            vz = summary["touchdown_speed_mps_mean"]
            print(f"trial {trial.number}: score {value:.4f}, {summary['successes']}/{summary['n']} landed, "
                  f"incl. failures {100 * summary['mean_error_including_failures_m']['value']:.1f} cm, "
                  f"u1 > 5 Hz {summary['u1_hf_rms_n_mean']:.2f} N, touchdown "
                  f"{'-' if vz is None else f'{vz:.2f}'} m/s", file=sys.stderr)
            return value

        if todo > 0:
            study.optimize(objective, n_trials=todo)
    best = study.best_trial
    items = overlay(dims, best.params)
    first = study.trials[0]
    write_overlay(args.out, items,
                  f"tune: best of {len(study.trials)} trials of study {args.study!r} (trial {best.number}), "
                  f"code {campaign.code_version()}\nseeds {args.seeds.start}-{args.seeds.stop - 1} at "
                  f"{args.speed} m/s (tuning seeds), score {best.value:.4f} (trial 0, the defaults: "
                  f"{first.value:.4f})\nuse: campaign --params-file {args.out}")
    summary = {"best_trial": best.number, "best_score": best.value, "defaults_score": first.value,
               "best_params": best.params, "best_attrs": best.user_attrs, "defaults_attrs": first.user_attrs,
               "trials": len(study.trials), "seeds": [args.seeds.start, args.seeds.stop - 1],
               "speed_mps": args.speed, "storage": storage, "code": campaign.code_version()}
    args.out.with_suffix(".json").write_text(json.dumps(summary, indent=1))
    print(f"best: trial {best.number}, score {best.value:.4f} (defaults {first.value:.4f}); "
          f"overlay: {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
