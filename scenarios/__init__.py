"""Scenario YAML files, installed as ``fgm_drake.scenarios`` (``paper.yaml``)."""

from importlib import resources
from pathlib import Path


def default_scenario_file() -> Path:
    """The embedded scenario file (scenarios/paper.yaml), which holds ``default``."""
    return Path(str(resources.files("fgm_drake.scenarios") / "paper.yaml"))
