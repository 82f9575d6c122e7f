"""Drake systems around the fgm_drake planner (importable as ``fgm_drake.systems``).

The public names are handed on here, as ``pydrake.systems.sensors`` does::

    from fgm_drake.systems import (FuzzyGmmGraspPlanner, GraspToGripperPose,
                                   KinectDepthNoise, MakeGraspStation, RgbdSegmenter,
                                   Scenario, load_scenario)

- :mod:`~fgm_drake.systems.perception`: LeafSystems ``RgbdSegmenter``,
  ``FuzzyGmmGraspPlanner``, ``GraspToGripperPose``, ``KinectDepthNoise``.
- :mod:`~fgm_drake.systems.control`: ``JointTrajectoryPlayer``, ``GravityCompensation``.
- :mod:`~fgm_drake.systems.scenario`: the scenario schema and loader.
- :mod:`~fgm_drake.systems.validation`: ``validate_scenario`` before running.
- :mod:`~fgm_drake.systems.object_models`: object models as users bring them
  (``prepare_model``: meshes, scale; inertia and placement checks).
- :mod:`~fgm_drake.systems.station`: the diagram builder ``MakeGraspStation``.
- :mod:`~fgm_drake.systems.grasp_planners`: one interface for every grasp
  planner (``make_grasp_planner``), ours and the peers
  (:mod:`~fgm_drake.systems.antipodal`, :mod:`~fgm_drake.systems.contact_graspnet`).
- :mod:`~fgm_drake.systems.motion`, :mod:`~fgm_drake.systems.trials`,
  :mod:`~fgm_drake.systems.batch`: grasp motions, trials and batches. A
  trial's spec and record are :mod:`~fgm_drake.systems.trial_records`', its
  simulated steps (settle, approach, lift, hold, judge: shared with a
  clutter scene, :mod:`~fgm_drake.systems.clutter`)
  :mod:`~fgm_drake.systems.grasp_play`'s, and
  :mod:`~fgm_drake.systems.runner` runs trials and scenes; a batch
  keeps its records with :mod:`~fgm_drake.systems.results`, runs trials with
  :mod:`~fgm_drake.systems.executors` and reports with
  :mod:`~fgm_drake.systems.batch_report`.
- :mod:`~fgm_drake.systems.commands`: the ``fgm-drake show`` and ``trials``
  subcommands, which the core command line registers.

Each name is imported on first use (PEP 562), so ``import fgm_drake.systems``
costs nothing and loads no pydrake, and a submodule importing another
through the package cannot make an import cycle.

This is the only part of fgm_drake that imports pydrake.
"""

from __future__ import annotations

import importlib

# Public name -> the submodule that defines it.
_EXPORTS = {
    "RgbdSegmenter": "perception",
    "FuzzyGmmGraspPlanner": "perception",
    "GraspToGripperPose": "perception",
    "KinectDepthNoise": "perception",
    "intrinsics_from_camera_info": "perception",
    "JointTrajectoryPlayer": "control",
    "GravityCompensation": "control",
    "Scenario": "scenario",
    "ObjectPlacement": "scenario",
    "DepthNoise": "scenario",
    "CalibrationError": "scenario",
    "RobotControl": "scenario",
    "load_scenario": "scenario",
    "scenario_names": "scenario",
    "with_changes": "scenario",
    "ScenarioError": "validation",
    "validate_scenario": "validation",
    "validate_trials": "validation",
    "MakeGraspStation": "station",
    "GraspStation": "station",
    "CapturedView": "station",
    "StationObject": "station",
    "ConfigureParser": "station",
    "object_catalogue": "object_models",
    "resolve_object": "object_models",
    "prepare_model": "object_models",
    "PreparedModel": "object_models",
    "ObjectModel": "scenario",
    "make_meshcat": "meshcat_view",
    "show_view": "meshcat_view",
    "plan_grasp_motion": "motion",
    "GraspMotion": "motion",
    "Unreachable": "motion",
    "TrialRunner": "runner",
    "TrialSetup": "trials",
    "TrialRecord": "trial_records",
    "Attempt": "trial_records",
    "setup_trial": "trials",
    "run_trial": "trials",
    "TrialSpec": "trial_records",
    "trial_specs": "trial_records",
    "OUTCOMES": "trial_records",
    "GraspPlay": "grasp_play",
    "play_grasp": "grasp_play",
    "run_batch": "batch",
    "BatchResult": "batch",
    "BatchInUse": "results",
    "load_results": "results",
    "GraspObservation": "grasp_planners",
    "GraspCandidate": "grasp_planners",
    "RankedGrasps": "grasp_planners",
    "GraspPlanner": "grasp_planners",
    "FgmGraspPlanner": "grasp_planners",
    "GRASP_PLANNERS": "grasp_planners",
    "make_grasp_planner": "grasp_planners",
    "observation_from_view": "grasp_planners",
    "observation_from_setup": "grasp_planners",
    "AntipodalGraspPlanner": "antipodal",
    "AntipodalConfig": "antipodal",
    "ContactGraspNetPlanner": "contact_graspnet",
    "ContactGraspNetConfig": "contact_graspnet",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))

