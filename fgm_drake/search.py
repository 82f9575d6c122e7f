"""The grasp search (paper Sect. 4.3 and Eq. 25): mask and depth in, the
best grasping rectangle and its 7-D gripper configuration out.

:func:`plan_grasp` measures the object once (:class:`ObjectScene`,
``fgm_drake/scene.py``), then searches:

- ``search="mixture"`` (the paper's): K starts at ``k_min``; each
  component's rectangle is checked for (1) width within the gripper's
  opening, (2) fingers clear of the object, (3) ``S(R) > tau``; the first
  K with a feasible rectangle wins, with its best ``S(R)``. At ``k_max``
  the plan says that no grasp was found and why each candidate failed.
  With ``selection="hold"`` (ours) the search goes ``hold_extra_k`` K
  further and :func:`_best_holding` picks among all feasible rectangles.
- ``search="exhaustive"``: the sliding-window baseline, every rectangle of
  a grid judged by the same rules and S(R).

Both judge rectangles in batches with :func:`fgm_drake.judge.judge` (one
height, width and finger test, one S(R) over all rectangles and pairs, with
the same numbers as judging them one by one,
``tests/test_reference_plans.py``), which gives a verdict per rectangle,
the opening to command included; the search only selects among them: it
picks the best feasible one with :func:`_best` (or :func:`_best_holding`),
times the stages with :class:`_StageClock` and assembles the plan with
:func:`_assemble`. The scene is measured once and only read.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from fgm_drake._seeded import fresh_rng
from fgm_drake.camera import CameraIntrinsics
from fgm_drake.config import GripperSpec, PlannerConfig
from fgm_drake.grasp_plan import Candidate, GraspPlan, MixtureFit
from fgm_drake.judge import judge
from fgm_drake.mixture import (
    FuzzyGaussianMixture,
    _single_gaussian,
    split_widest,
)
from fgm_drake.rectangle import (
    GraspRectangle,
    RectangleBatch,
    axis_ratios,
    rectangles_from_gaussians,
    turned_rectangles,
)
from fgm_drake.scene import ObjectScene

logger = logging.getLogger(__name__)

# The exhaustive search judges this many rectangles at a time (memory: a
# few (batch, object points) arrays).
_EXHAUSTIVE_BATCH = 128


@dataclass
class _StageClock:
    """Times of a plan's stages, from ``time.perf_counter()`` [s]: the plan
    started at ``start`` and its scene was measured at ``prepared``; ``fit_s``
    and ``score_s`` add up the mixture fits and the judging."""

    start: float
    prepared: float
    fit_s: float = 0.0
    score_s: float = 0.0

    def timing_ms(self) -> dict[str, float]:
        """``GraspPlan.timing_ms``: each stage and the total up to now [ms]."""
        return {
            "prepare": (self.prepared - self.start) * 1e3,
            "fit": self.fit_s * 1e3,
            "score": self.score_s * 1e3,
            "total": (time.perf_counter() - self.start) * 1e3,
        }


def _best(candidates: list[Candidate]) -> Candidate | None:
    """The feasible candidate with the highest S(R) (the first of equals),
    None when none is feasible."""
    feasible = [c for c in candidates if c.feasible]
    return max(feasible, key=lambda c: c.quality or 0.0) if feasible else None


def _holding_enough(scene: ObjectScene, config: PlannerConfig,
                    candidates: list[Candidate]) -> list[Candidate]:
    """Those of ``candidates`` whose pads would hold at least
    ``config.min_grip_height_m`` of the object's side
    (:meth:`ObjectScene.held_heights`); all of them when that is 0."""
    if config.min_grip_height_m <= 0 or not candidates:
        return list(candidates)
    held = scene.held_heights(RectangleBatch.of([c.rectangle for c in candidates]),
                              np.array([c.top_height_m for c in candidates]),
                              np.array([c.fingertip_height_m for c in candidates]))
    return [c for c, h in zip(candidates, held, strict=True) if h >= config.min_grip_height_m]


def _best_holding(scene: ObjectScene, config: PlannerConfig,
                  feasible: list[Candidate], holding: list[Candidate]) -> Candidate:
    """The feasible candidate (of several K) most likely to hold once lifted.

    Grasps on a part too thin for the pads (``config.min_grip_height_m``)
    come after all others. A commanded opening at the gripper's maximum
    (within ``config.full_opening_tolerance_m``) is the sign of a grasp
    across an object's widest part: the scissors' finger loops, with the
    heavy blades free to swing out, the pliers' spread handles. Such
    grasps come next to last. Among the others, ``selection="hold"`` keeps
    the paper's order (lowest K, then best S(R)); ``"hold_centroid"``
    takes the closing line nearest the visible centroid (best S(R) among
    equals). ``holding`` are those of ``feasible`` that hold by enough
    (:func:`_holding_enough`, as the search loop found them).
    """
    feasible = holding or feasible
    offsets_m, margins_m = hold_measures(scene, config, feasible)
    pool = np.flatnonzero(margins_m > config.full_opening_tolerance_m)
    if not pool.size:
        pool = np.arange(len(feasible))
    if config.selection == "hold_centroid":
        order = sorted(pool, key=lambda i: (offsets_m[i], -feasible[i].quality))
        return feasible[order[0]]
    lowest_k = min(feasible[i].k for i in pool)
    return _best([feasible[i] for i in pool if feasible[i].k == lowest_k])


def _holds_short_of_full(scene: ObjectScene, config: PlannerConfig,
                         candidates: list[Candidate]) -> bool:
    """Whether some feasible candidate's commanded opening stays short of the
    gripper's maximum (by more than ``config.full_opening_tolerance_m``):
    then ``selection="hold"`` takes one of the lowest feasible K, the best
    of those short of full, and more K cannot change that."""
    return any(scene.gripper.max_opening_m - c.opening_m
               > config.full_opening_tolerance_m for c in candidates if c.feasible)


def hold_measures(scene: ObjectScene, config: PlannerConfig,
                  candidates: list[Candidate]) -> tuple[np.ndarray, np.ndarray]:
    """What makes a grasp hold, per candidate (R,) [m]: the distance from
    its closing line to the visible centroid (gravity's lever about the
    line the pads hold) and the commanded opening's margin from the
    gripper's maximum (an opening at the maximum is a grasp across an
    object's widest part)."""
    offsets_m = scene.centroid_offsets_m(
        RectangleBatch.of([c.rectangle for c in candidates]),
        np.array([c.top_height_m for c in candidates]))
    margins_m = np.array([scene.gripper.max_opening_m - c.opening_m for c in candidates])
    return offsets_m, margins_m


def _assemble(
    scene: ObjectScene,
    config: PlannerConfig,
    clock: _StageClock,
    best: Candidate | None,
    *,
    k: int,
    candidates: list[Candidate],
    fits: list[MixtureFit],
    reason: str,
) -> GraspPlan:
    """The plan: ``best`` (None: no grasp) turned into a gripper pose and
    opening, with what was tried and the stage times up to now."""
    grasp = None if best is None else scene.grasp(best, config)
    return GraspPlan(
        found=best is not None,
        k=k,
        grasp=grasp,
        candidates=candidates,
        fits=fits,
        support_plane=scene.plane,
        n_points=int(scene.points_px.shape[0]),
        reason=reason,
        timing_ms=clock.timing_ms(),
    )


def _fit(
    points: np.ndarray, k: int, config: PlannerConfig, previous: MixtureFit | None
) -> MixtureFit:
    """The K-component mixture of the shape points (P, 2) [px]; with
    ``init="split"`` the K - 1 fit ``previous`` seeds it."""
    if k == 1:
        # Eq. 19-20 in closed form, as FuzzyGaussianMixture(1) fits it,
        # without the estimator's log-likelihood the planner does not use
        # (the scene's points are checked).
        mean, covariance = _single_gaussian(points, config.reg_covar)
        return MixtureFit(1, np.ones(1), mean[None], covariance[None], 0, True)
    init: dict = {}
    if config.init == "split" and previous is not None and previous.k == k - 1:
        weights, means, covariances = split_widest(
            previous.weights, previous.means, previous.covariances
        )
        init = {"weights_init": weights, "means_init": means, "covariances_init": covariances}
    model = FuzzyGaussianMixture(
        k,
        method=config.mixture,
        fuzziness=config.fuzziness,
        tol=config.tol,
        max_iter=config.max_iter,
        reg_covar=config.reg_covar,
        random_state=fresh_rng((config.seed, k)),
        **init,
    )
    # The scene's points are checked; non-convergence is reported in the
    # plan, per K, not warned about.
    model._fit(points, warn=False)
    return MixtureFit(
        k, model.weights_, model.means_, model.covariances_, model.n_iter_, model.converged_
    )


def _judge(
    k: int,
    rects: list[GraspRectangle],
    scene: ObjectScene,
    config: PlannerConfig,
    rngs: list[np.random.Generator | tuple[int, ...]],
    components: Sequence[int],
    *,
    openings: bool = True,
) -> list[Candidate]:
    """The candidates of rectangles ``rects`` (component ``components[i]``
    of K = ``k``): their verdicts (:func:`~fgm_drake.judge.judge`, all at
    once; ``openings`` as it takes it), with K and component."""
    return [Candidate(k, component, v.rectangle, v.width_m, v.quality, v.finger_overlap_px,
                      v.top_height_m, v.fingertip_height_m, v.rejected, v.opening_m)
            for component, v in zip(components, judge(scene, rects, config, rngs,
                                                      openings=openings), strict=True)]


def _exhaustive_rectangles(scene: ObjectScene, config: PlannerConfig) -> list[GraspRectangle]:
    """Rectangles slid over the object: centres on a grid of object pixels,
    closing angles every ``exhaustive_angle_step_deg``, widths from 1 cm to
    the gripper's opening every ``exhaustive_width_step_m``; height = width / 2
    as for the mixture's rectangles."""
    stride = config.exhaustive_stride_px
    centres = scene.points_px[
        (np.rint(scene.points_px[:, 0]).astype(int) % stride == 0)
        & (np.rint(scene.points_px[:, 1]).astype(int) % stride == 0)
    ]
    if centres.shape[0] == 0:
        centres = scene.points_px[:1]
    # Pixels per metre at the object, from its median depth.
    px_per_m = scene.intrinsics.fx / float(np.median(scene.object_depths_m))
    widths_m = np.arange(0.01, scene.gripper.max_opening_m + 1e-9, config.exhaustive_width_step_m)
    angles = np.radians(np.arange(-90.0, 90.0, config.exhaustive_angle_step_deg))
    return [
        GraspRectangle((float(u), float(v)), float(angle), float(w * px_per_m),
                       float(w * px_per_m * config.height_ratio))
        for u, v in centres for angle in angles for w in widths_m
    ]


def _search_exhaustive(scene: ObjectScene, config: PlannerConfig,
                       clock: _StageClock) -> GraspPlan:
    """The sliding-window baseline in the style of Jiang et al. and Lenz et
    al.: every rectangle of :func:`_exhaustive_rectangles` is judged by the
    same rules and S(R); the best feasible one wins. Not the paper's method:
    it measures what the shape approximation saves."""
    rectangles = _exhaustive_rectangles(scene, config)
    judged: list[Candidate] = []
    for first in range(0, len(rectangles), _EXHAUSTIVE_BATCH):
        chunk = rectangles[first:first + _EXHAUSTIVE_BATCH]
        rngs = [np.random.default_rng([config.seed, 0, first + i]) for i in range(len(chunk))]
        # Only the best's opening is needed: the grasp measures it.
        judged += _judge(0, chunk, scene, config, rngs, range(first, first + len(chunk)),
                         openings=False)
    clock.score_s = time.perf_counter() - clock.prepared
    feasible = [c for c in judged if c.feasible]
    best = _best(feasible)
    if best is not None:
        reason = (f"exhaustive search: best of {len(feasible)} feasible rectangles "
                  f"(of {len(judged)}) has S(R) = {best.quality:.3f}")
    else:
        reason = f"exhaustive search: none of {len(judged)} rectangles is feasible"
    # Keep the plan small: the best few and a count, not every rectangle.
    kept = sorted(feasible, key=lambda c: -(c.quality or 0.0))[:20]
    plan = _assemble(scene, config, clock, best, k=0, candidates=kept, fits=[], reason=reason)
    plan.timing_ms["rectangles"] = float(len(judged))
    return plan


def _mixture_rectangles(fit: MixtureFit, config: PlannerConfig
                        ) -> tuple[list[GraspRectangle], list[int], list[tuple[int, ...]]]:
    """Each component's Eq. 21-22 rectangle and, for a round one
    (``config.round_axis_ratio``), its ``round_turns - 1`` turned rectangles
    (:func:`~fgm_drake.rectangle.turned_rectangles`); with the component of
    each and the seed of its S(R) pairs (the paper's rectangle keeps the
    draws of ``np.random.default_rng([seed, K, component])``, as without
    the turns)."""
    paper = rectangles_from_gaussians(fit.means, fit.covariances, config.width_scale,
                                      config.height_ratio)
    rects: list[GraspRectangle] = []
    components: list[int] = []
    seeds: list[tuple[int, ...]] = []
    round_ = (axis_ratios(fit.covariances) >= config.round_axis_ratio if config.round_turns > 1
              else np.zeros(fit.k, dtype=bool))
    for i, rect in enumerate(paper):
        rects.append(rect)
        components.append(i)
        seeds.append((config.seed, fit.k, i))
        if round_[i]:
            turned = turned_rectangles(rect, fit.covariances[i], config.round_turns,
                                       config.width_scale, config.height_ratio)
            rects.extend(turned)
            components.extend([i] * len(turned))
            seeds.extend((config.seed, fit.k, i, j) for j in range(1, len(turned) + 1))
    return rects, components, seeds


def _with_grips(k: int, judged: list[Candidate], rects: list[GraspRectangle],
                components: list[int], seeds: list[tuple[int, ...]], scene: ObjectScene,
                config: PlannerConfig) -> list[Candidate]:
    """``width_rule="grip"``: the rectangles ``rects`` (as ``judged``) that
    a rule before S(R) refused (too wide, the palm or a finger on the
    object) refitted to what the pads would close on
    (:meth:`ObjectScene.grip_rectangles`) and judged; each refit follows
    its source's candidate, with its component. The first refit of a
    source keeps its S(R) seed, the others (one finger in a gap) extend it.
    A rectangle the paper's rules accept stands as it is: refitting those
    too moved 99 of table2's 110 grasps."""
    refused = [i for i, c in enumerate(judged) if c.quality is None]
    if not refused:
        return judged
    grips: list[GraspRectangle] = []
    sources: list[int] = []
    grip_seeds: list[tuple[int, ...]] = []
    count: dict[int, int] = {}
    for j, rect in scene.grip_rectangles([rects[i] for i in refused], config):
        i = refused[j]
        if rect == rects[i]:
            continue  # nothing to close on along its line
        n = count.get(i, 0)
        count[i] = n + 1
        grips.append(rect)
        sources.append(i)
        grip_seeds.append(seeds[i] if n == 0 else (*seeds[i], 1000 + n))
    if not grips:
        return judged
    refits = _judge(k, grips, scene, config, grip_seeds, [components[i] for i in sources])
    after: dict[int, list[Candidate]] = {}
    for i, candidate in zip(sources, refits, strict=True):
        after.setdefault(i, []).append(candidate)
    return [c for i, source in enumerate(judged) for c in (source, *after.get(i, ()))]


def _search_mixture(scene: ObjectScene, config: PlannerConfig,
                    clock: _StageClock) -> GraspPlan:
    """The paper's search: K from ``k_min`` up, until some component's
    rectangle is feasible; the best of that K wins."""
    candidates: list[Candidate] = []
    held_enough: list[Candidate] = []
    fits: list[MixtureFit] = []
    best: Candidate | None = None
    previous: MixtureFit | None = None
    # "hold" looks this many K beyond the first with a feasible rectangle.
    extra_k = 0 if config.selection == "paper" else config.hold_extra_k
    first_feasible_k: int | None = None
    first_any_k: int | None = None
    k = config.k_min
    for k in range(config.k_min, config.k_max + 1):
        tick = time.perf_counter()
        fit = _fit(scene.points_px, k, config, previous)
        fits.append(fit)
        previous = fit
        tock = time.perf_counter()
        clock.fit_s += tock - tick
        rects, components, rngs = _mixture_rectangles(fit, config)
        judged = _judge(k, rects, scene, config, rngs, components)
        if config.width_rule == "grip":
            judged = _with_grips(k, judged, rects, components, rngs, scene, config)
        candidates.extend(judged)
        clock.score_s += time.perf_counter() - tock
        if first_any_k is None and _best(judged) is not None:
            first_any_k = k
        # "hold" with min_grip_height_m counts only grasps the pads hold by
        # enough: until one is found the search goes on.
        holding = [c for c in judged if c.feasible]
        if config.selection != "paper":
            holding = _holding_enough(scene, config, holding)
            held_enough.extend(holding)
        if first_feasible_k is None and holding:
            first_feasible_k = k
            if config.selection == "hold" and _holds_short_of_full(scene, config, holding):
                # A K further only adds candidates after these in hold's order.
                break
        if first_feasible_k is not None and k >= first_feasible_k + extra_k:
            break

    if first_feasible_k is None:
        # Nothing held by enough: the thin grasps of the first feasible K on.
        first_feasible_k = first_any_k
    if first_feasible_k is not None:
        if config.selection != "paper":
            best = _best_holding(scene, config, [c for c in candidates if c.feasible],
                                 held_enough)
        else:
            best = _best([c for c in candidates if c.k == first_feasible_k])
    if best is None:
        reason = (
            f"no feasible grasp for K = {config.k_min}..{config.k_max}: "
            + "; ".join(f"K={c.k}#{c.component}: {c.rejected}" for c in candidates)
        )
        logger.info(reason)
    elif config.selection != "paper":
        reason = (f"holding grasp at K = {best.k} (#{best.component}) with S(R) = "
                  f"{best.quality:.3f}, of the feasible rectangles of K = "
                  f"{first_feasible_k}..{k}")
    else:
        reason = f"feasible grasp at K = {k} with S(R) = {best.quality:.3f}"
    return _assemble(scene, config, clock, best, k=k if best is None else best.k,
                     candidates=candidates, fits=fits, reason=reason)


def plan_grasp(
    mask: np.ndarray,
    depth: np.ndarray,
    intrinsics: CameraIntrinsics,
    gripper: GripperSpec | None = None,
    config: PlannerConfig | None = None,
    *,
    obstacles: np.ndarray | None = None,
) -> GraspPlan:
    """:func:`fgm_drake.plan_grasp` (``fgm_drake/planner.py``: the same
    parameters, return value and errors) with the kernels of the active
    path as they are: the entry point loads them first, so that no plan's
    clock holds their loading."""
    start = time.perf_counter()
    config = config or PlannerConfig()
    scene = ObjectScene.from_mask(mask, depth, intrinsics, gripper, config, obstacles)
    clock = _StageClock(start, prepared=time.perf_counter())
    if config.search == "exhaustive":
        return _search_exhaustive(scene, config, clock)
    plan = _search_mixture(scene, config, clock)
    if plan.found or config.top_layer_depth_m <= 0:
        return plan
    return _on_top_layer(plan, scene, mask, depth, intrinsics, gripper, config, obstacles,
                         clock)


def _on_top_layer(plan: GraspPlan, scene: ObjectScene, mask: np.ndarray, depth: np.ndarray,
                  intrinsics: CameraIntrinsics, gripper: GripperSpec | None,
                  config: PlannerConfig, obstacles: np.ndarray | None,
                  clock: _StageClock) -> GraspPlan:
    """``top_layer_depth_m``: the search again on the object's top layer
    (:meth:`ObjectScene.top_layer`: a tall box's top face, a cup's rim), on
    the whole object's support plane, the rest of the object an obstacle
    the fingers must clear. Returns the plan ``plan`` of the whole mask
    when the layer is the whole mask, too small, or holds no grasp either
    (its reasons then follow the whole mask's)."""
    mask = np.asarray(mask, dtype=bool)
    layer = scene.top_layer(mask, np.asarray(depth, dtype=float), config.top_layer_depth_m)
    n_layer = int(np.count_nonzero(layer))
    if n_layer < config.min_object_area_px or n_layer == int(np.count_nonzero(mask)):
        return plan
    rest = mask & ~layer
    occupied = rest if obstacles is None else (rest | np.asarray(obstacles, dtype=bool))
    top = ObjectScene.from_mask(layer, depth, intrinsics, gripper, config, occupied,
                                support=scene.plane)
    layer_plan = _search_mixture(top, config, clock)
    if layer_plan.found:
        layer_plan.reason = f"top layer ({n_layer} px): {layer_plan.reason}"
        return layer_plan
    plan.reason += f"; top layer ({n_layer} px): {layer_plan.reason}"
    plan.timing_ms = clock.timing_ms()
    return plan
