"""The parameter overlays shipped in bench/overlays/: each names only parameters its node has,
and every core builds with it (a renamed or refused parameter would otherwise surface only as
a failed campaign)."""

from __future__ import annotations

from pathlib import Path

import pytest
from precland_bringup.closed_loop import InProcessLanding
from precland_bringup.scenario import LandingScenario, load_overlay, params_file
from precland_common.core.params import load_params_file

OVERLAYS = sorted((Path(__file__).resolve().parents[1] / "bench" / "overlays").glob("*.yaml"))


def test_the_overlays_are_found():
    assert {p.name for p in OVERLAYS} >= {"fast_target.yaml", "tracker_turn.yaml"}


@pytest.mark.parametrize("path", OVERLAYS, ids=lambda p: p.name)
def test_an_overlay_names_known_parameters_and_every_core_builds_with_it(path):
    overlay = load_overlay(path)
    for node, values in overlay.items():
        known = set(load_params_file(params_file(node), node))
        unknown = set(values) - known
        assert values and not unknown, f"{path.name}: unknown {node} parameters {unknown}"
    scn = LandingScenario(extra=overlay)
    for node, values in overlay.items():
        got = scn.node_values(node)
        assert {k: got[k] for k in values} == values
    landing = InProcessLanding(scn)  # builds and validates the simulator, tracker, planner, controller
    for name, value in overlay.get("landing_planner", {}).items():
        assert getattr(landing.planner_params, name) == value
