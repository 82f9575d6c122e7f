"""What names a trial in its record, in one place and free of pydrake.

Every trial record starts with the same header (:func:`record_header`),
whether the trial ran (``fgm_drake.systems.trials``) or its worker died
(``fgm_drake.systems.executors``). The command line offers :data:`PLANNERS`
without loading Drake.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

if TYPE_CHECKING:  # trials.py imports this module; the type is for readers only
    from fgm_drake.systems.trials import TrialSpec

# The planners a batch can compare on the same trials: the paper's, the
# single Gaussian (K = 1 always) and the exhaustive sliding-window search.
PLANNERS = ("fgm", "single_gaussian", "exhaustive")


def record_header(spec: TrialSpec, seed: int) -> dict:
    """The keys a trial record starts with: ``id`` (``planner/object/NNN``),
    ``object``, ``trial`` (its number), ``planner`` and ``seed`` (the
    scenario's random seed, which with the object and trial number fixes
    every random draw)."""
    return {"id": spec.id, "object": spec.object, "trial": spec.trial,
            "planner": spec.planner, "seed": seed}
