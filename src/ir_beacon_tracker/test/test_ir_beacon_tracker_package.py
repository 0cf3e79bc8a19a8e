"""Package shape: parameter file in sync with the dataclasses and their docs, install layout.

(That the core never imports ROS is checked for every package in test/test_workspace.py.)
"""

from pathlib import Path

import yaml
from ir_beacon_tracker.parameters import DOCS, build, parameter_defaults

PKG = Path(__file__).resolve().parents[1]


def test_yaml_holds_every_parameter_with_its_default_and_a_description():
    config = PKG / "config" / "ir_beacon_tracker.yaml"
    assert config.is_symlink() and config.resolve() == (PKG.parents[1] / "config" / "ir_beacon_tracker.yaml")
    values = yaml.safe_load(config.read_text())["/**/ir_beacon_tracker"]["ros__parameters"]
    defaults = parameter_defaults()
    assert set(values) == set(defaults) == set(DOCS)
    for name, default in defaults.items():
        expected = list(default) if isinstance(default, tuple) else default
        assert values[name] == (round(expected, 6) if isinstance(expected, float) else expected), name
    build(values)  # validates


def test_installed_share_has_package_xml_and_config():
    from ament_index_python.packages import get_package_share_directory

    share = Path(get_package_share_directory("ir_beacon_tracker"))
    assert (share / "package.xml").is_file()
    assert (share / "config" / "ir_beacon_tracker.yaml").is_file()


def test_the_envelope_parameters_are_declared_with_the_shared_defaults_and_change_at_run_time():
    from ir_beacon_tracker.parameters import parameter_specs
    from precland_common.core.envelope import ENVELOPE_DOCS, Envelope

    specs = {s.name: s for s in parameter_specs()}
    for name in ENVELOPE_DOCS:
        spec = specs[f"envelope.{name}"]
        assert spec.default == getattr(Envelope(), name) and spec.doc.runtime, name
    *_, node = build({"envelope.max_target_distance_m": 20})
    assert node.envelope == Envelope(max_target_distance_m=20.0)
