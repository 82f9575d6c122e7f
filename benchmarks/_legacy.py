"""The numpy core as it was at an earlier commit, importable beside today's.

``reference_core()`` copies ``fgm_drake/*.py`` of the commit whose plans
``tests/data/reference_plans.json`` records (read with ``git show``, so no
work tree changes) into a temporary package named ``fgm_drake_<commit>``,
with its own imports renamed, and imports it. Benchmarks then time the old
and the new planner side by side in one run.
"""

from __future__ import annotations

import importlib
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[1]
REFERENCE_PLANS = ROOT / "tests" / "data" / "reference_plans.json"


def reference_commit() -> str:
    """The commit the reference plans were recorded on (40 hex digits)."""
    return json.loads(REFERENCE_PLANS.read_text())["commit"]


def _git(*args: str) -> str:
    return subprocess.run(["git", *args], cwd=ROOT, capture_output=True, text=True,
                          check=True).stdout


def reference_core(commit: str | None = None) -> ModuleType:
    """The package ``fgm_drake`` of ``commit`` (default: the reference
    plans' commit), imported as ``fgm_drake_<first 7 digits>``."""
    commit = commit or reference_commit()
    name = f"fgm_drake_{commit[:7]}"
    if name in sys.modules:
        return sys.modules[name]
    # A fixed folder per commit, its files rewritten only when they differ,
    # so that a commit's numba kernels stay in their cache between runs.
    folder = Path(tempfile.gettempdir()) / "fgm_drake_legacy" / name
    folder.mkdir(parents=True, exist_ok=True)
    for path in _git("ls-tree", "--name-only", commit, "fgm_drake/").split():
        if path.endswith(".py"):
            text = re.sub(r"\bfgm_drake\b", name, _git("show", f"{commit}:{path}"))
            target = folder / Path(path).name
            if not target.exists() or target.read_text() != text:
                target.write_text(text)
    sys.path.insert(0, str(folder.parent))
    return importlib.import_module(name)


def reference_module(submodule: str, commit: str | None = None) -> ModuleType:
    """One module of the reference core, e.g. ``"planner"`` or ``"mixture"``."""
    package = reference_core(commit)
    return importlib.import_module(f"{package.__name__}.{submodule}")
