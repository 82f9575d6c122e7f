"""The planner's numba kernels loaded before a plan's clock starts.

:func:`warm_up` compiles (or loads from numba's cache) every kernel the
planner uses by planning once on a synthetic view; :func:`ready` does that
once per process on the numba path, before the first plan starts its clock
(:func:`fgm_drake.plan_grasp`, ``fgm_drake/planner.py``, calls it). It
lives here, above the planner, so that ``fgm_drake/kernels.py``, which
every stage imports to pick its path, imports none of them.

``python -m fgm_drake.compile_kernels`` compiles the kernels into numba's
cache once, so no later process's first plan waits for it (``make`` runs
this after installing).
"""

from __future__ import annotations

import logging
import time

import numpy as np

from fgm_drake import kernels
from fgm_drake.config import PlannerConfig
from fgm_drake.kinect import KINECT_V1_NOISE
from fgm_drake.search import plan_grasp
from fgm_drake.segmentation import segment
from fgm_drake.synthetic import render

logger = logging.getLogger(__name__)

# Whether ready() has loaded the kernels in this process.
_ready: bool = False


def warm_up() -> float:
    """Compiles (or loads from numba's cache) every kernel the planner uses
    (and the simulated Kinect's depth noise), by planning once on a
    synthetic tape roll (``ring``) with the paper's planner and with the
    scenarios' (``finger_check="hidden"``, ``selection="hold"``,
    ``round_turns=12``), both mixtures; returns the seconds it took. A new
    environment's first plan otherwise pays this (some 20-30 s on 2 cores);
    ``make`` runs it once after installing. ImportError without numba."""
    global _ready
    _ready = True  # a later ready() in this process has nothing to do
    start = time.perf_counter()
    with kernels.kernels("numba"):
        scene = render("ring", depth_noise=True, seed=0)
        mask = segment(scene.color, scene.depth, scene.background_color, scene.background_depth)
        scenario_planner = PlannerConfig().replace(
            finger_check="hidden", selection="hold", round_turns=12)
        for config in (PlannerConfig(), scenario_planner):
            for method in ("fuzzy", "em"):
                plan_grasp(mask, scene.depth, scene.intrinsics,
                           config=config.replace(mixture=method))
        # The simulated Kinect's noise, on its float32 depth images.
        KINECT_V1_NOISE.apply(scene.depth.astype(np.float32), np.zeros(scene.depth.shape))
    return time.perf_counter() - start


def ready() -> None:
    """Called before a plan starts its clock: on the numba path, the first
    call in a process loads every kernel's machine code (compiling it, in a
    new environment) through :func:`warm_up`, so no plan's ``timing_ms``
    includes that once-per-process cost; it is logged instead. Later
    calls, and the numpy path, return at once."""
    global _ready
    # The numpy path, also where numba was asked for but is not installed.
    if _ready or kernels.active_kernels() != "numba":
        return
    _ready = True
    seconds = warm_up()
    if seconds > 5.0:
        logger.warning("compiled the planner's numba kernels in %.1f s (once per environment; "
                       "python -m fgm_drake.compile_kernels does it ahead)", seconds)
    else:
        logger.info("loaded the planner's numba kernels in %.2f s", seconds)


if __name__ == "__main__":
    print("fgm_drake: compiling the planner's numba kernels (once per environment) ...",
          flush=True)
    print(f"fgm_drake: kernels ready in {warm_up():.1f} s")
