"""The project's SDF models, installed as ``fgm_drake.models``.

The folder is the ROS-style package ``fgm_drake_models`` (``package.xml``):
``package://fgm_drake_models/baxter_like/baxter_like.sdf``, ``.../table/table.sdf``
and ``.../objects/<name>.sdf``.
"""

from pathlib import Path

PACKAGE_NAME = "fgm_drake_models"


def package_xml() -> Path:
    """The path of the package.xml that registers ``package://fgm_drake_models``."""
    return Path(__file__).resolve().parent / "package.xml"
