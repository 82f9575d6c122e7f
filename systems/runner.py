"""Running trials: :class:`TrialRunner` dispatches each spec to a single
trial (:mod:`fgm_drake.systems.trials`) or, in a scenario of several objects
per scene, to a clutter scene (:mod:`fgm_drake.systems.clutter`); it keeps
one station per object and planner and the peer planners made, records a
trial's crash as its outcome, and writes each trial's overlay picture and
Meshcat replay.

This module imports both trials and clutter; neither imports it (nor each
other), so there is no import circle.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from fgm_drake.io import write_color
from fgm_drake.overlay import draw_plan
from fgm_drake.planner import GraspPlan
from fgm_drake.systems.clutter import SceneRecord, run_scene
from fgm_drake.systems.physics import PhysicsError
from fgm_drake.systems.planner_names import PEER_PLANNERS
from fgm_drake.systems.scenario import Scenario
from fgm_drake.systems.station import GraspStation, MakeGraspStation
from fgm_drake.systems.trial_records import TrialRecord, TrialSpec
from fgm_drake.systems.trials import TrialSetup, planner_scenario, run_trial, setup_trial

if TYPE_CHECKING:  # drawing code only where something is drawn
    from pydrake.geometry import Meshcat

    from fgm_drake.systems.grasp_planners import GraspPlanner

logger = logging.getLogger(__name__)


class TrialRunner:
    """Runs trials of one scenario, building one station per object and
    planner on first use and reusing it.

    A peer planner (``antipodal``, ``contact_graspnet``) is made on its first
    trial and kept (Contact-GraspNet's worker process starts once) until
    :meth:`close`; its trials share the ``fgm`` stations, whose scenario is
    the peers' too.

    ``overlay_dir`` receives a picture of each trial's plan; ``html_dir`` a
    Meshcat replay of each trial (needs ``meshcat``). Trials simulate in
    contexts without render engines (:meth:`GraspStation.simulation_context`,
    views and plans in the station's perception context).
    """

    def __init__(
        self,
        scenario: Scenario,
        *,
        meshcat: Meshcat | None = None,
        overlay_dir: Path | None = None,
        html_dir: Path | None = None,
    ) -> None:
        scenario.validate()
        self.scenario = scenario
        self.meshcat = meshcat
        self.overlay_dir = overlay_dir
        self.html_dir = html_dir
        if html_dir is not None and meshcat is None:
            raise ValueError("HTML replays need a Meshcat instance")
        self._stations: dict[tuple[str, str], GraspStation] = {}
        self._peers: dict[str, GraspPlanner] = {}

    def station(self, spec: TrialSpec) -> GraspStation:
        key = (spec.object, "fgm" if spec.planner in PEER_PLANNERS else spec.planner)
        if key not in self._stations:
            scenario = planner_scenario(self.scenario, spec.planner)
            self._stations[key] = MakeGraspStation(
                scenario, scenario.objects[spec.object_index], meshcat=self.meshcat)
        return self._stations[key]

    def adopt_stations(self, stations: dict[int, GraspStation]) -> None:
        """Takes stations already built from this scenario for its objects
        (keyed by their index in ``scenario.objects``; what
        :func:`~fgm_drake.systems.validation.validate_trials` returns), so
        that the trials of our planner do not build them again. Ignored where
        the runner builds stations of its own kind: with a Meshcat, for
        scenes of several objects."""
        if self.meshcat is not None or self.scenario.objects_per_scene > 1:
            return
        labels = self.scenario.object_labels()
        for index, station in stations.items():
            self._stations.setdefault((labels[index], "fgm"), station)

    def peer(self, planner: str) -> GraspPlanner | None:
        """The peer planner called ``planner``, made on first use; None for ours."""
        if planner not in PEER_PLANNERS:
            return None
        if planner not in self._peers:
            from fgm_drake.systems.grasp_planners import make_grasp_planner

            self._peers[planner] = make_grasp_planner(planner, self.scenario)
        return self._peers[planner]

    def close(self) -> None:
        """Closes the peers made (Contact-GraspNet's worker process); idempotent."""
        for peer in self._peers.values():
            peer.close()
        self._peers.clear()

    def __enter__(self) -> TrialRunner:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def run(self, spec: TrialSpec) -> TrialRecord | SceneRecord:
        """Runs one trial (or scene); never raises for the trial's own
        failures: an exception becomes outcome ``error`` with its traceback."""
        wall_start = time.perf_counter()
        try:
            with self._replay(spec):
                if self.scenario.objects_per_scene > 1:
                    # A scene of several objects (systems/clutter.py).
                    record = run_scene(planner_scenario(self.scenario, spec.planner), spec,
                                       meshcat=self.meshcat, overlay_dir=self.overlay_dir)
                    record.wall_time_s = time.perf_counter() - wall_start
                    return record
                setup = setup_trial(self.station(spec), spec, renderers=False)
                self._write_overlay(setup)
                if self.meshcat is not None:
                    target = setup.X_WO_rest.translation()
                    self.meshcat.SetCameraPose(target + np.array([0.6, 0.5, 0.45]), target)
                record = run_trial(setup, peer=self.peer(spec.planner))
        except PhysicsError as error:  # while settling, before the first attempt
            logger.warning("trial %s: %s", spec.id, error)
            record = TrialRecord.of(spec, self.scenario.random_seed).failed(error)
        except Exception as error:  # noqa: BLE001 - a trial's crash must not end the batch
            logger.exception("trial %s failed", spec.id)
            record = TrialRecord.of(spec, self.scenario.random_seed).failed(error)
        record.wall_time_s = time.perf_counter() - wall_start
        return record

    @contextmanager
    def _replay(self, spec: TrialSpec) -> Iterator[None]:
        """Records the trial in Meshcat and writes its replay (with ``html_dir``)."""
        if self.meshcat is None or self.html_dir is None:
            yield
            return
        self.meshcat.Delete("/fgm")
        self.meshcat.StartRecording(frames_per_second=30.0)
        try:
            yield
        finally:
            self.meshcat.StopRecording()
            self.meshcat.PublishRecording()
            self.html_dir.mkdir(parents=True, exist_ok=True)
            (self.html_dir / f"{spec.id.replace('/', '_')}.html").write_text(
                self.meshcat.StaticHtml())
            self.meshcat.DeleteRecording()

    def _write_overlay(self, setup: TrialSetup) -> None:
        if self.overlay_dir is None:
            return
        self.overlay_dir.mkdir(parents=True, exist_ok=True)
        # A peer's grasp is a 6-DoF pose, not one of our rectangles: its
        # picture shows the view and the mask it planned on.
        plan = (GraspPlan.nothing(f"{setup.spec.planner} plans in 3-D")
                if setup.spec.planner in PEER_PLANNERS else setup.plan)
        write_color(self.overlay_dir / f"{setup.spec.id.replace('/', '_')}.png",
                    draw_plan(plan, setup.mask, setup.view.color))
