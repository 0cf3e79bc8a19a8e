"""Read a ROS 2 parameter file (``node: ros__parameters: ...``) into flat dotted names.

The in-process closed loop and the benchmarks use the same config/*.yaml
files as the nodes, through this one reader, so a tuned value can never
differ between `ros2 run` and a campaign.
"""

from __future__ import annotations

from pathlib import Path

import yaml


def _flatten(tree: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            out.update(_flatten(value, name + "."))
        else:
            out[name] = value
    return out


def load_params_file(path: Path, node_name: str) -> dict:
    """Flat ``{dotted.name: value}`` of ``node_name``'s ros__parameters in ``path``."""
    data = yaml.safe_load(Path(path).read_text()) or {}
    section = data.get(node_name) or data.get("/" + node_name) or data.get("/**")
    if section is None or "ros__parameters" not in section:
        raise KeyError(f"{path}: no '{node_name}: ros__parameters:' section")
    return _flatten(section["ros__parameters"])
