"""``fgm-drake show``: one simulated view, planned and drawn in Meshcat."""

from __future__ import annotations

import logging
import time
from pathlib import Path

from fgm_drake.systems.meshcat_view import make_meshcat, show_view
from fgm_drake.systems.scenario import load_scenario
from fgm_drake.systems.station import MakeGraspStation
from fgm_drake.systems.trial_records import TrialSpec
from fgm_drake.systems.trials import setup_trial
from fgm_drake.systems.validation import validate_scenario

logger = logging.getLogger(__name__)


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
    meshcat = make_meshcat(port, announce=wait or html is None)
    station = MakeGraspStation(scenario, object_spec, meshcat=meshcat)
    # The trial's own view: the object settled where the trial leaves it.
    setup = setup_trial(station, TrialSpec(station.object.name, object_index, trial),
                        labels=True)
    show_view(meshcat, station, setup.context, setup.view, setup.plan)
    plan = setup.plan
    if plan.found:
        p = station.X_WG(setup.context).translation()
        print(f"{station.object.name}: grasp at K={plan.k}, "
              f"S(R)={plan.grasp.candidate.quality:.3f}, opening {plan.grasp.opening_m * 1000:.1f}"
              f" mm, X_WG at ({p[0]:.3f}, {p[1]:.3f}, {p[2]:.3f}) m, planned in "
              f"{plan.timing_ms['total']:.1f} ms")
    else:
        print(f"{station.object.name}: no grasp: {plan.reason}")
    if html is not None:
        html.parent.mkdir(parents=True, exist_ok=True)
        html.write_text(meshcat.StaticHtml())
        print(f"wrote {html}: the scene as a self-contained page (open it in a browser; no "
              "server needed)")
    if wait or html is None:
        # Not with --html --no-wait: the server is gone when the command ends.
        print(f"Meshcat: {meshcat.web_url()}")
    if wait:
        print("press Ctrl-C to stop")
        try:
            while True:
                time.sleep(1.0)
        except KeyboardInterrupt:
            pass
    return 0
