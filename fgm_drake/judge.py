"""Every rule of the paper's Eq. 25 on grasping rectangles, in one call:
:func:`judge` returns a :class:`Verdict` per rectangle.

The rules are checked in the paper's order and stop at the first failure:
(1) the width at the object's top within the gripper's opening, (1b) with
``config.palm_check``, the palm clear of the object, (2) the
fingers clear of the object (``config.finger_check``; with ``"hidden"`` a
rectangle whose fingers land is first widened until they clear,
:func:`~fgm_drake.opening.widening_extras`), (3) ``S(R) > tau``. All
rectangles are measured at once on the scene (:meth:`ObjectScene.measure`),
which is only read: the verdicts hold everything the search selects on,
the opening each kept rectangle would command included.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fgm_drake.config import PlannerConfig
from fgm_drake.opening import widening_extras
from fgm_drake.rectangle import GraspRectangle, RectangleBatch
from fgm_drake.scene import Measures, ObjectScene


@dataclass(frozen=True)
class Verdict:
    """One rectangle judged.

    ``rectangle`` is the rectangle as judged (widened where its fingers
    landed, ``finger_check="hidden"``); ``width_m`` its width at the
    object's top [m]; ``top_height_m`` and ``fingertip_height_m`` heights
    above the support plane [m]; ``finger_overlap_px`` the object's pixels
    under its finger strips and ``strip_area_px`` the strips' area (0 and 0
    when too wide to check); ``opening_m`` the opening its grasp would
    command [m] (NaN for a rejected rectangle, or where not asked for);
    ``quality`` S(R) (None when an earlier rule failed; NaN when it could
    not be measured); ``rejected`` None for a feasible rectangle, else the
    reason.
    """

    rectangle: GraspRectangle
    width_m: float
    top_height_m: float
    fingertip_height_m: float
    finger_overlap_px: int
    strip_area_px: int
    opening_m: float
    quality: float | None
    rejected: str | None

    @property
    def feasible(self) -> bool:
        return self.rejected is None


def judge(scene: ObjectScene, rects: Sequence[GraspRectangle], config: PlannerConfig,
          rngs: Sequence[np.random.Generator | tuple[int, ...]], *,
          openings: bool = True) -> list[Verdict]:
    """The verdicts on ``rects`` (R), in their order: one measure of all
    (heights, widths, finger test and, with a 3-D test, openings), the
    widening of those whose fingers land (``finger_check="hidden"``), one
    S(R) of those whose fingers clear (pairs drawn from ``rngs[i]``, a
    generator or the seed of a fresh one). With ``openings``, the opening of
    every feasible rectangle is measured where the measure did not give it
    (a widened rectangle, or ``finger_check="pixels"``), in one finger test;
    without, those stay NaN (:meth:`ObjectScene.grasp` measures the chosen
    one's)."""
    given = list(rects)
    given_batch = RectangleBatch.of(given)
    measured = scene.measure(given_batch, config)
    max_opening = scene.gripper.max_opening_m
    limit = config.max_finger_overlap
    # The verdicts in Python numbers: R is a handful, and numpy's per-element
    # calls cost more than the comparisons.
    widths = measured.width_m.tolist()
    overlaps, areas = measured.overlap_px.tolist(), measured.strip_area_px.tolist()
    narrow = [i for i, width in enumerate(widths) if width <= max_opening]
    palm = [False] * len(given)
    if config.palm_check and narrow:
        hits = scene.palm_hits(given_batch.take(np.array(narrow)), measured.top_m[narrow],
                               measured.fingertips_m[narrow])
        for i, hit in zip(narrow, hits.tolist(), strict=True):
            palm[i] = hit
        narrow = [i for i in narrow if not palm[i]]
    judged = given
    if config.finger_check == "hidden":
        landed = [i for i in narrow if overlaps[i] > limit * areas[i]]
        if landed:
            judged = _widen_to_clear(scene, config, given, measured, landed, widths, overlaps,
                                     areas)
    clear = [i for i in narrow if overlaps[i] <= limit * areas[i]]
    qualities: list[float | None] = [None] * len(judged)
    if clear:
        every = len(clear) == len(judged)
        batch = given_batch if judged is given else RectangleBatch.of(judged)
        clear_quality = scene.qualities(
            batch if every else batch.take(np.array(clear)),
            measured.top_m if every else measured.top_m[clear], [rngs[i] for i in clear],
            config)
        for i, q in zip(clear, clear_quality.tolist(), strict=True):
            qualities[i] = q
    tops, tips = measured.top_m.tolist(), measured.fingertips_m.tolist()
    measured_openings = measured.opening_m.tolist()
    verdicts: list[Verdict] = []
    to_measure: list[int] = []
    for i, rect in enumerate(judged):
        q = qualities[i]
        opening = math.nan
        if widths[i] > max_opening:
            rejected = (
                f"too wide: {widths[i] * 1000:.1f} mm > gripper opening "
                f"{max_opening * 1000:.1f} mm"
            )
        elif palm[i]:
            rejected = (
                f"palm meets the object (a part over {scene.gripper.finger_length_m * 1000:.0f}"
                " mm above the fingertips under the palm)"
            )
        elif overlaps[i] > limit * areas[i]:
            rejected = (
                f"finger lands on the object ({overlaps[i]} of {areas[i]} px under the "
                "finger strips)"
            )
        else:
            # Not measured (a width that is no number): S(R) NaN, as rejected.
            q = math.nan if q is None else q
            rejected = (
                None
                if q > config.quality_threshold
                else f"quality S(R) = {q:.3f} <= {config.quality_threshold:.2f}"
            )
            if rejected is None:
                # The measure's opening is its own width's: not a widened one's.
                if rect is given[i] and not math.isnan(measured_openings[i]):
                    opening = measured_openings[i]
                elif openings:
                    to_measure.append(i)
        verdicts.append(Verdict(rect, widths[i], tops[i], tips[i], overlaps[i], areas[i],
                                opening, q, rejected))
    if to_measure:
        *_, found = scene.fingers_and_openings(
            RectangleBatch.of([judged[i] for i in to_measure]),
            np.array([widths[i] for i in to_measure]), measured.top_m[to_measure],
            measured.fingertips_m[to_measure], config)
        for i, opening in zip(to_measure, found.tolist(), strict=True):
            verdicts[i] = _with_opening(verdicts[i], opening)
    return verdicts


def _with_opening(verdict: Verdict, opening_m: float) -> Verdict:
    return Verdict(verdict.rectangle, verdict.width_m, verdict.top_height_m,
                   verdict.fingertip_height_m, verdict.finger_overlap_px,
                   verdict.strip_area_px, opening_m, verdict.quality, verdict.rejected)


def _widen_to_clear(scene: ObjectScene, config: PlannerConfig, rects: list[GraspRectangle],
                    measured: Measures, landed: list[int], widths: list[float],
                    overlaps: list[int], areas: list[int]) -> list[GraspRectangle]:
    """The rectangles ``landed`` (their fingers land; finger_check="hidden":
    the hidden space beside an object is often only its unseen far side)
    tried wider (:func:`~fgm_drake.opening.widening_extras`), all widths of
    all of them in one finger test; the narrowest width that clears
    replaces the rectangle, its entries of the judge's lists ``widths``
    [m], ``overlaps`` and ``areas`` [px] with it. Returns the rectangles as
    judged (the list given when none clears)."""
    gripper = scene.gripper
    limit = config.max_finger_overlap
    width_m = measured.width_m
    px_per_m = np.array([r.width_px for r in rects]) / np.where(width_m > 0, width_m, 1.0)
    tried = [(i, extra_m) for i in landed
             for extra_m in widening_extras(width_m[i], gripper.opening_margin_m,
                                            gripper.max_opening_m)]
    if not tried:
        return rects
    which = np.array([i for i, _ in tried])
    wider = [rects[i].widened(extra_m * px_per_m[i]) for i, extra_m in tried]
    new_overlap, new_area = scene.finger_overlaps(
        RectangleBatch.of(wider), gripper.finger_thickness_m * px_per_m[which],
        measured.top_m[which], measured.fingertips_m[which], config.finger_check)
    judged = list(rects)
    done: set[int] = set()
    for j in np.flatnonzero(new_overlap <= limit * new_area):
        i = int(which[j])
        if i not in done:
            done.add(i)
            judged[i] = wider[j]
            widths[i] = float(width_m[i] + tried[j][1])
            overlaps[i], areas[i] = int(new_overlap[j]), int(new_area[j])
    return judged if done else rects
