"""Checking a scenario before anything runs.

A batch that discovers a mistake in its scenario at trial 37 has wasted the
first 36 and records the mistake as a trial failure. :func:`validate_scenario`
instead does, once and up front, everything a trial would do that can fail
on bad input: check every value, check the placement against the table, and
resolve, parse and build the station of every object. Building a station
takes about 0.15 s per object on the project's 2-core machines.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable

from fgm_drake.systems.scenario import ObjectModel, Scenario
from fgm_drake.systems.station import (
    GraspStation,
    MakeGraspStation,
    check_placement_on_table,
    resolve_object,
)
from fgm_drake.systems.trial_records import TrialSpec

logger = logging.getLogger(__name__)

# Drake's parser messages can run to many lines; the first ones say what is wrong.
_MAX_MESSAGE_CHARS = 400


class ScenarioError(ValueError):
    """A scenario that cannot run. The message names the file, the field or
    object, and what to do, in one or two lines."""


def _short(error: BaseException) -> str:
    text = " ".join(line.strip() for line in str(error).strip().splitlines()[:3])
    return text if len(text) <= _MAX_MESSAGE_CHARS else text[: _MAX_MESSAGE_CHARS - 3] + "..."


def objects_to_check(scenario: Scenario, specs: Iterable[TrialSpec]) -> list[int]:
    """The indices into ``scenario.objects`` of the entries that the trials
    ``specs`` build, in order of first use: all of them for a scenario of
    scenes (each scene draws from the whole list)."""
    if scenario.objects_per_scene > 1:
        return list(range(len(scenario.objects)))
    return list(dict.fromkeys(spec.object_index for spec in specs))


def validate_trials(scenario: Scenario, specs: Iterable[TrialSpec], *,
                    source: str = "the scenario") -> dict[int, GraspStation]:
    """:func:`validate_scenario` for the objects that the trials ``specs``
    build (:func:`objects_to_check`); returns their stations keyed by their
    index in ``scenario.objects``, what
    :meth:`~fgm_drake.systems.runner.TrialRunner.adopt_stations` takes."""
    checked = objects_to_check(scenario, specs)
    stations = validate_scenario(scenario, source=source,
                                 objects=[scenario.objects[i] for i in checked])
    return dict(zip(checked, stations, strict=True))


def validate_scenario(
    scenario: Scenario,
    *,
    source: str = "the scenario",
    objects: Iterable[str | ObjectModel] | None = None,
) -> list[GraspStation]:
    """Raises :class:`ScenarioError` when any trial of ``scenario`` would fail
    on bad input rather than on the grasp itself; returns the stations it
    built, one per object entry checked, in their order (a caller that runs
    the trials in this process hands them to
    :meth:`~fgm_drake.systems.runner.TrialRunner.adopt_stations` rather than
    building them again).

    Parameters
    ----------
    scenario : the scenario to check.
    source : where it came from, for the message, e.g.
        ``"scenarios/mine.yaml, scenario 'mine'"``.
    objects : the object entries to check (default: all of ``scenario.objects``).
    """
    try:
        scenario.validate()
        check_placement_on_table(scenario)
    except ValueError as error:
        raise ScenarioError(f"{source}: {error}") from None
    entries = list(scenario.objects if objects is None else objects)

    def where(spec: str | ObjectModel) -> str:
        index = scenario.objects.index(spec) if spec in scenario.objects else None
        field = f"objects[{index}]" if index is not None else "object"
        name = spec.file if isinstance(spec, ObjectModel) else spec
        return f"{source}, {field} {name!r}"

    # Names first (no parsing): a typo is reported before any model is built.
    for spec in entries:
        try:
            resolve_object(spec.file if isinstance(spec, ObjectModel) else spec)
        except ValueError as error:
            raise ScenarioError(f"{where(spec)}: {error}") from None
    stations = []
    for spec in entries:
        try:
            stations.append(MakeGraspStation(scenario, spec))
        except (ValueError, RuntimeError, OSError) as error:
            raise ScenarioError(
                f"{where(spec)}: {_short(error)}\n"
                "  fix the model file or remove the entry from the scenario's objects"
            ) from None
        logger.info("%s builds", where(spec))
    return stations
