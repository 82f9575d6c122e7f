"""``fgm-drake show``: one simulated view, planned and drawn in Meshcat."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.framework import Context

from fgm_drake.planner import GraspPlan
from fgm_drake.systems.meshcat_view import make_meshcat, show_view
from fgm_drake.systems.scenario import ObjectModel, Scenario, load_scenario
from fgm_drake.systems.self_calibration import self_calibrate
from fgm_drake.systems.station import (
    CapturedView,
    GraspStation,
    MakeGraspStation,
    sample_calibration_error,
    sample_object_pose,
)
from fgm_drake.systems.validation import validate_scenario

logger = logging.getLogger(__name__)


@dataclass
class PlannedView:
    """A station, its context after one capture, what the camera saw and the plan."""

    station: GraspStation
    context: Context
    background: CapturedView
    view: CapturedView
    plan: GraspPlan


def trial_rng(scenario: Scenario, object_index: int, trial: int) -> np.random.Generator:
    """The random stream of one trial: the same for the same scenario seed,
    object and trial number, whatever else runs."""
    return np.random.default_rng([scenario.random_seed, object_index, trial])


def plan_view(
    scenario: Scenario,
    object_spec: str | ObjectModel,
    *,
    object_index: int = 0,
    trial: int = 0,
    meshcat: Meshcat | None = None,
    station: GraspStation | None = None,
    before_capture: Callable[[Context], None] | None = None,
    labels: bool = True,
) -> PlannedView:
    """Places the object at the trial's random pose, takes the background and
    the object views (each with its own noise seed), and plans.

    ``before_capture(context)`` runs after the object is placed, e.g. to let
    it settle in a simulation of the context. With ``correction:
    self_calibration`` the camera then looks at the robot's arm once
    (:func:`~fgm_drake.systems.self_calibration.self_calibrate`). ``labels=False`` renders no
    label images (the views' ``label`` is None): the planner never sees them.
    """
    station = station or MakeGraspStation(scenario, object_spec, meshcat=meshcat)
    rng = trial_rng(scenario, object_index, trial)
    context = station.create_context()
    station.set_object_pose(context, sample_object_pose(station, rng))
    station.to_gripper_pose.set_calibration_error(
        station.to_gripper_pose.GetMyMutableContextFromRoot(context),
        sample_calibration_error(scenario, rng),
    )
    noise_seeds = rng.integers(0, 2**31, size=2)
    if before_capture is not None:
        before_capture(context)
    if scenario.calibration_error.correction == "self_calibration":
        self_calibrate(station, context, noise_seed=int(rng.integers(0, 2**31)))
    background = station.capture_background(context, int(noise_seeds[0]), label=labels)
    station.set_noise_seed(context, int(noise_seeds[1]))
    view = station.capture(context, label=labels)
    return PlannedView(station, context, background, view, station.plan(context))


def run_show(
    *,
    scenario_file: Path,
    name: str,
    object_spec: str | None,
    trial: int,
    html: Path | None,
    port: int | None,
    wait: bool,
) -> int:
    scenario = load_scenario(scenario_file, name)
    labels = scenario.object_labels()
    object_spec = object_spec or labels[0]
    object_index = labels.index(object_spec) if object_spec in labels else 0
    if object_spec in labels:  # a scenario's object, by name
        object_spec = scenario.objects[object_index]
    # A mistake ends the command before a server starts.
    validate_scenario(scenario, source=f"{scenario_file}, scenario {name!r}",
                      objects=[object_spec])
    meshcat = make_meshcat(port)
    planned = plan_view(scenario, object_spec, object_index=object_index, trial=trial,
                        meshcat=meshcat)
    show_view(meshcat, planned.station, planned.context, planned.view, planned.plan)
    plan = planned.plan
    if plan.found:
        X_WG = planned.station.diagram.GetOutputPort("X_WG").Eval(planned.context)
        p = X_WG.translation()
        print(f"{planned.station.object_name}: grasp at K={plan.k}, "
              f"S(R)={plan.grasp.candidate.quality:.3f}, opening {plan.grasp.opening_m * 1000:.1f}"
              f" mm, X_WG at ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) m, planned in "
              f"{plan.timing_ms['total']:.1f} ms")
    else:
        print(f"{planned.station.object_name}: no grasp: {plan.reason}")
    if html is not None:
        html.parent.mkdir(parents=True, exist_ok=True)
        html.write_text(meshcat.StaticHtml())
        print(f"wrote {html}")
    print(f"Meshcat: {meshcat.web_url()}")
    if wait:
        print("press Ctrl-C to stop")
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
    return 0
