"""Configuration of the planner and the gripper.

Every field has the paper's value as its default where the paper gives one
(f = 2.5, N = 100, tau = 0.7, K from 1, weights 0.6 colour / 0.4 depth); the
others were chosen by measurement (see ``benchmarks/``) and say so.
"""


import dataclasses
import math
from dataclasses import dataclass

# Choices are plain strings (checked in validate()) so that these dataclasses
# load from scenario YAML with Drake's yaml_load_typed as they are.


def _require(condition: bool, message: str) -> None:
    if not condition:
        raise ValueError(message)


def _require_choice(name: str, value: object, choices: tuple[str, ...]) -> None:
    _require(value in choices, f"{name} must be one of {choices}, got {value!r}")


def _require_positive(name: str, value: float) -> None:
    _require(
        isinstance(value, (int, float)) and math.isfinite(value) and value > 0,
        f"{name} must be a finite number > 0, got {value!r}",
    )


def _require_nonnegative(name: str, value: float) -> None:
    _require(
        isinstance(value, (int, float)) and math.isfinite(value) and value >= 0,
        f"{name} must be a finite number >= 0, got {value!r}",
    )


@dataclass
class GripperSpec:
    """A parallel-jaw gripper, in metres.

    The defaults describe the project's idealised Baxter-like electric gripper
    (``../shared/notes/robot-and-camera-facts.md``).
    """

    # Largest distance between the pads' inner faces [m].
    max_opening_m: float = 0.10
    # Thickness of one finger along the closing direction [m]; the strip the
    # finger occupies outside each jaw line must be free of the object.
    finger_thickness_m: float = 0.010
    # How far the fingertips go below the object's top surface [m].
    grasp_depth_m: float = 0.015
    # The fingertips never go closer than this to the support plane [m]:
    # low enough that the pads reach a 7 mm wrench and the middle of an
    # 11 mm pen (at 5 mm both slipped out in simulated trials).
    min_clearance_m: float = 0.002
    # The fingers open up to this much wider than the grasping rectangle
    # where the object leaves room [m], for pose error.
    opening_margin_m: float = 0.02
    # Width of a finger pad across the closing direction [m]: the band of
    # the object the pads close on (PlannerConfig.width_rule = "grip").
    pad_width_m: float = 0.0135
    # How far the palm lies above the fingertips [m] (the pads' length):
    # an object part higher than that under the palm stops the gripper
    # short of its grasp (PlannerConfig.palm_check).
    finger_length_m: float = 0.09
    # The palm's footprint [m]: along the closing direction, and across it.
    palm_length_m: float = 0.15
    palm_width_m: float = 0.05

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raises ValueError naming the first field out of range."""
        _require_positive("GripperSpec.max_opening_m", self.max_opening_m)
        for name in ("pad_width_m", "finger_length_m", "palm_length_m", "palm_width_m"):
            _require_positive(f"GripperSpec.{name}", getattr(self, name))
        _require_positive("GripperSpec.finger_thickness_m", self.finger_thickness_m)
        _require_nonnegative("GripperSpec.grasp_depth_m", self.grasp_depth_m)
        _require_nonnegative("GripperSpec.min_clearance_m", self.min_clearance_m)
        _require_nonnegative("GripperSpec.opening_margin_m", self.opening_margin_m)


@dataclass
class PlannerConfig:
    """Parameters of segmentation, shape approximation and grasp scoring.

    Units are given per field: pixels (px), metres (m), or none. (No
    ``from __future__ import annotations`` here: Drake's YAML loader reads
    the field types themselves.)
    """

    # --- Segmentation (paper Sect. 3.2) -----------------------------------
    # "rgbd" is Eq. 3 (colour and depth, weighted); "color" is Eq. 2;
    # "plane" (not in the paper) needs no background images: objects are
    # what stands above the support plane fitted to the depth image
    # (fgm_drake/support_segmentation.py).
    segmentation: str = "rgbd"
    # Eq. 3 weight of each colour channel (colour in [0, 1]).
    color_weight: float = 0.6
    # Eq. 3 weight of the normalised depth difference.
    depth_weight: float = 0.4
    # Eq. 3 threshold on the weighted distance. Not in the paper: with the
    # 0.6 colour weight a shadow whose colour distance is under 0.5 (a grey
    # table darkened to 60 %) stays out, while an object of the table's own
    # colour at least depth_scale_m tall (0.4 * 1 = 0.4) is kept.
    rgbd_threshold: float = 0.3
    # Eq. 2 threshold on the colour distance (colour in [0, 1]).
    color_threshold: float = 0.12
    # Height change that counts as a full unit of normalised depth [m]: a
    # 1 cm tall object moves D' as much as a full colour change. On the
    # simulated Kinect's views 1 cm keeps thin objects (pliers, scissors)
    # that 1.5 cm loses, with no noise speckle.
    depth_scale_m: float = 0.01
    # Radius of the morphological opening that removes speckle [px]; 0 = off.
    # Off by default: it erases parts under 3 px wide (wire handles, blades,
    # a pen at 1 m), and stray noise is already dropped with every component
    # but the object's.
    opening_radius_px: int = 0
    # Holes in the mask up to this area are filled [px]; larger ones (the
    # hole of a tape roll) are kept. 0 = no filling.
    max_hole_area_px: int = 40
    # A mask with fewer object pixels than this is treated as empty [px];
    # segment_objects drops smaller specks and splits off no smaller object.
    min_object_area_px: int = 30
    # segment_objects splits touching objects where the depth of
    # neighbouring pixels differs by more than this [m] (continued along
    # jumps of 0.6 times it); 0 = no split. An object top seen 1 m away at
    # 35-55 degrees changes depth by 1.5-3 mm per pixel, Kinect noise by
    # about 3 mm between neighbours. Chosen on 72 simulated scenes of 2-4
    # objects (benchmarks/segment_objects.py --seed 7): 12 mm split 71 % of
    # touching pairs, 14 mm 60 %, 16 mm 50 %, but at 10 mm depth noise
    # shatters single objects (27 %); 14 mm keeps a margin from that cliff.
    # On the held-out draw (seed 12) 12 and 14 mm both split 48 %.
    split_depth_step_m: float = 0.014
    # How split lines are drawn: "hysteresis" continues the jumps along
    # weaker ones and closes one-pixel gaps (48 % of touching pairs split on
    # the held-out draw); "jumps" takes the jumps alone (37 % at 8 mm).
    split_edges: str = "hysteresis"
    # segment_objects also splits along concave creases, where the depth's
    # curvature is below minus this [m / px^2] (one object's side rising
    # from another, no jump between them); 0 = off. On the draw seeded 7 of
    # benchmarks/segment_objects.py, with the 14 mm step: 2 mm/px^2 split
    # 67 % of touching pairs (60 % without creases) and got the number of
    # objects right in 52 of 72 scenes (49 without); 1 mm/px^2 cuts single
    # objects on noise (23 of 72), 3 mm/px^2 split 62 %.
    split_crease_curvature_m_per_px2: float = 0.002
    # segmentation="rgbd": segment_objects also splits each object along
    # colour edges that are a change of material and a depth step (an
    # object lying on another with a step under split_depth_step_m; see
    # fgm_drake.segmentation.split_color_boundaries). Off by default; on in
    # the pile scenario, where on its first 20 piles it took objects at IoU
    # >= 0.8 from 44 % to 54 % and touching pairs split right from 26 to
    # 45 of 206 (benchmarks/segment_piles.py); on 18 scenes of 2-4 objects
    # (benchmarks/segment_objects.py --scenes 2) 7 -> 8 of 13 pairs split
    # right, 3 -> 1 merged, one object's IoU 0.64 -> 0.51.
    split_color_edges: bool = False
    # A colour edge: neighbouring pixels differing by more than this in a
    # channel (colour in [0, 1]; 9 / 255). The simulated camera's colour has
    # no noise and shading changes by 1-2 counts a pixel; 0.05 kept the
    # dark blue of a flashlight and a wrench's dark grey together in
    # places (52 % at IoU >= 0.8, 37 pairs split), 0.025 cut more noise
    # (52 %, 45) than 0.035 (54 %, 45).
    split_color_edge_step: float = 0.035
    # ... split where the depth steps across it by at least this [m]
    # (median over the boundary of the two sides' local planes carried to
    # it): two-coloured objects' own boundaries measured under 4 mm on the
    # piles; 3 mm gave 52 % at IoU >= 0.8, 5 mm 52 %, 4 mm 54 %.
    split_color_depth_step_m: float = 0.004
    # segmentation="plane": a pixel is object where its depth is nearer
    # than the support plane's along its ray by more than
    # plane_min_height_m + plane_height_per_m2 * z^2 [m] (z its depth [m];
    # depth noise grows with z^2): 6 mm at 1 m, where the simulated Kinect's
    # table pixels reach 5.3 mm in 1 % of cases; 4.4 mm at 0.45 m (a
    # RealSense D435's table within 2 mm). A thin object's parts (the
    # 7 mm wrench: median 7 mm, a quarter under 5 mm) need colour too.
    plane_min_height_m: float = 0.004
    plane_height_per_m2: float = 0.002
    # segmentation="plane" with colour: a pixel half that high counts too
    # where its colour is this far from the table's (colour in [0, 1], as
    # Eq. 2) and it joins a pixel above the full height; 0 = depth alone.
    plane_color_threshold: float = 0.12

    # --- Shape approximation (Sect. 4.2-4.3) --------------------------------
    # "fuzzy" is the paper's fuzzy EM (Eq. 13-18), "em" the normal EM (Eq. 9-12).
    mixture: str = "fuzzy"
    # Degree of fuzziness m (> 1) of fuzzy EM. Not in the paper: chosen by
    # the sweep in benchmarks/planner.py, where m = 1.2 needed the fewest
    # iterations (about half of EM's at tol 1e-5) for a fit within 0.015
    # nats/point of EM's; m = 2 needs more and fits worse.
    fuzziness: float = 1.2
    # Stop when the mean log-likelihood changes by less than this.
    tol: float = 1e-3
    # Most EM iterations per fit.
    max_iter: int = 100
    # Added to covariance diagonals [px^2].
    reg_covar: float = 1e-3
    # "kmeans++" seeds every K afresh; "split" warm-starts K from the K - 1
    # fit by splitting its widest component. On the 20 reference views
    # (tests/reference_cases.py) "split" finds the same K and grasps
    # as often, at a lower median S(R) (0.911 against 0.929), and saves no
    # time (fewer EM iterations with the 10 cm gripper, more with a 5 cm one).
    init: str = "kmeans++"
    # Mask pixels are subsampled to at most this many points.
    max_points: int = 600
    # Seed of every random choice of the planner.
    seed: int = 0

    # --- Grasping rectangle (Sect. 4.1, Eq. 21-22) --------------------------
    # f: width = f * 2 * sqrt(lambda_2).
    width_scale: float = 2.5
    # height = height_ratio * width.
    height_ratio: float = 0.5
    # What a rectangle's width is judged and commanded on: "ellipse" is the
    # paper's (Eq. 21, f sigma: about 1.45 times a square's side, plus the
    # side faces the camera sees); "grip" (ours) also refits each rectangle
    # the paper's rules refuse before S(R) (too wide, a finger on the
    # object) to what the pads would close on: the object's points above
    # the fingertips within the pads' band along its closing line, split
    # where a finger fits between them (a cup's wall, a U's arm); their
    # span and, when several, each part is a rectangle judged beside it
    # (ObjectScene.grip_rectangles). Rectangles the paper accepts stand:
    # refitting those too moved 99 of table2's 110 grasps (narrower
    # rectangles score lower S(R) on the same line; the scissors then held
    # at K = 1 across the pivot and dropped, 3 of 4).
    width_rule: str = "ellipse"
    # Beyond the paper: a rectangle whose palm would meet the object (a
    # part higher than the fingers are long, under the palm's footprint)
    # is rejected: a tall box's front face, grasped at its middle.
    palm_check: bool = False
    # Beyond the paper: when no rectangle of the whole mask is feasible, the
    # search is run again on its top layer, the mask's pixels within
    # top_layer_depth_m of the object's top (a tall box's top face, a cup's
    # rim without its inside), on the same support plane; 0 = off [m].
    top_layer_depth_m: float = 0.0
    # Beyond the paper: a feasible rectangle whose pads would hold less than
    # this much of the object's side (the median height of its points along
    # the closing line, in the pads' band, above the fingertips, which stay
    # min_clearance_m above the support) comes after every other one,
    # and the search goes on up to k_max for one that holds more: a 3 mm
    # blade gives the pads 1 mm and slips out (a spatula is held by its
    # handle); 0 = off [m]. A part this thin and nothing thicker is still
    # tried.
    min_grip_height_m: float = 0.0

    # Beyond the paper: a Gaussian whose axis ratio sqrt(lambda_2 / lambda_1)
    # is at least round_axis_ratio has no meaningful minor axis (a binder
    # clip's near-square outline); its rectangle is also judged turned by
    # every 180 / round_turns deg, each as wide as Eq. 21 makes it along
    # its own closing axis. round_turns = 1 is the paper (the minor axis only).
    round_turns: int = 1
    round_axis_ratio: float = 0.9

    # How the fingers' landing is checked: "points" tests the object's 3-D
    # points under where the fingers descend (right for a tilted camera that
    # sees a hole's inner wall), "hidden" also the space the camera cannot
    # see behind them (along its rays, down to the support), "pixels" the
    # paper's test in the image (the same grasp as "points" or the views'
    # "hidden" on all 20 reference views, tests/reference_cases.py).
    finger_check: str = "points"
    # Share of the finger strips' area that may lie on object pixels: the
    # paper allows none; one pixel of segmentation noise along a strip's
    # edge is about 3 %, and a finger that really lands covers far more.
    max_finger_overlap: float = 0.03

    # --- Grasp quality (Eq. 23-25) -------------------------------------------
    # N: contact pairs sampled per rectangle.
    n_pairs: int = 100
    # tau of Eq. 25: a feasible rectangle has S(R) > quality_threshold.
    quality_threshold: float = 0.7
    # "line": the jaws close along the line through p1 and p2 from outside
    # the rectangle (see fgm_drake.quality); "segment": from p1 and p2, the
    # paper's reading (a different grasp on 5 of the 20 reference views,
    # median S(R) 0.911 against 0.929).
    contact_model: str = "line"
    # Standard deviation of the Gaussian that smooths the mask before its
    # gradient gives contact normals [px].
    normal_smoothing_px: float = 2.0

    # --- Adaptive K (Sect. 4.3) ------------------------------------------------
    k_min: int = 1
    k_max: int = 6

    # --- Which feasible grasp wins -------------------------------------------
    # "paper": the first K with a feasible rectangle, its best S(R) (Eq. 25).
    # "hold" (ours): among the feasible rectangles of that K and the next
    # hold_extra_k, those whose commanded opening is at the gripper's
    # maximum (a grasp across the widest part) come last, the rest in the
    # paper's order; "hold_centroid": the rest by their closing line's
    # distance from the visible centroid (fgm_drake/search.py, _best_holding).
    # Only search="mixture" has several K to choose among.
    selection: str = "paper"
    # How many K beyond the first feasible one "hold" fits and judges.
    hold_extra_k: int = 2
    # "hold": a commanded opening this close to the gripper's maximum counts
    # as full [m]. One of the opening's widening steps (opening_margin_m / 4).
    # On table2 0.5 mm let clip/007 trade its K = 1 grasp (held) for one
    # 1.7 mm short of the maximum across the same wide part, which slipped.
    full_opening_tolerance_m: float = 0.005

    # --- Search ------------------------------------------------------------------
    # "mixture": the paper's planner; "exhaustive": the sliding-window
    # baseline (Jiang et al., Lenz et al.) judged by the same rules and S(R).
    search: str = "mixture"
    # Exhaustive search grid: centre stride [px], angle step [deg], width step [m].
    exhaustive_stride_px: int = 6
    exhaustive_angle_step_deg: float = 15.0
    exhaustive_width_step_m: float = 0.01

    def __post_init__(self) -> None:
        self.validate()

    def validate(self) -> None:
        """Raises ValueError naming the first field out of range."""
        _require_choice("PlannerConfig.segmentation", self.segmentation,
                        ("rgbd", "color", "plane"))
        _require_choice("PlannerConfig.mixture", self.mixture, ("fuzzy", "em"))
        _require_choice("PlannerConfig.init", self.init, ("kmeans++", "split"))
        _require_choice("PlannerConfig.contact_model", self.contact_model, ("line", "segment"))
        _require_choice("PlannerConfig.finger_check", self.finger_check,
                        ("points", "hidden", "pixels"))
        _require_choice("PlannerConfig.search", self.search, ("mixture", "exhaustive"))
        _require_choice("PlannerConfig.width_rule", self.width_rule, ("ellipse", "grip"))
        _require_choice("PlannerConfig.selection", self.selection,
                        ("paper", "hold", "hold_centroid"))
        _require_choice("PlannerConfig.split_edges", self.split_edges, ("hysteresis", "jumps"))
        _require(isinstance(self.split_color_edges, bool),
                 f"PlannerConfig.split_color_edges must be true or false, "
                 f"got {self.split_color_edges!r}")
        _require(
            isinstance(self.split_color_edge_step, (int, float))
            and not isinstance(self.split_color_edge_step, bool)
            and 0.0 < self.split_color_edge_step < 1.0,
            "PlannerConfig.split_color_edge_step must be a number in (0, 1) (a colour "
            f"difference, colour in [0, 1]), got {self.split_color_edge_step!r}",
        )
        _require_positive("PlannerConfig.split_color_depth_step_m", self.split_color_depth_step_m)
        for name in ("plane_min_height_m", "plane_height_per_m2", "plane_color_threshold"):
            _require_nonnegative(f"PlannerConfig.{name}", getattr(self, name))
        for name in ("exhaustive_angle_step_deg", "exhaustive_width_step_m"):
            _require_positive(f"PlannerConfig.{name}", getattr(self, name))
        for name in ("color_weight", "depth_weight", "reg_covar", "tol", "max_finger_overlap",
                     "split_depth_step_m", "split_crease_curvature_m_per_px2",
                     "full_opening_tolerance_m", "top_layer_depth_m", "min_grip_height_m"):
            _require_nonnegative(f"PlannerConfig.{name}", getattr(self, name))
        for name in (
            "rgbd_threshold",
            "color_threshold",
            "depth_scale_m",
            "width_scale",
            "height_ratio",
            "normal_smoothing_px",
        ):
            _require_positive(f"PlannerConfig.{name}", getattr(self, name))
        _require(
            math.isfinite(self.fuzziness) and self.fuzziness > 1.0,
            f"PlannerConfig.fuzziness must be > 1 (m = 1 is hard clustering), "
            f"got {self.fuzziness!r}",
        )
        _require(
            0.0 <= self.round_axis_ratio <= 1.0,
            f"PlannerConfig.round_axis_ratio must be in [0, 1], got {self.round_axis_ratio!r}",
        )
        _require(
            0.0 <= self.quality_threshold < 1.0,
            f"PlannerConfig.quality_threshold must be in [0, 1), got {self.quality_threshold!r}",
        )
        _require(isinstance(self.palm_check, bool),
                 f"PlannerConfig.palm_check must be true or false, got {self.palm_check!r}")
        for name in ("opening_radius_px", "max_hole_area_px", "min_object_area_px",
                     "hold_extra_k"):
            value = getattr(self, name)
            _require(
                isinstance(value, int) and value >= 0,
                f"PlannerConfig.{name} must be an integer >= 0, got {value!r}",
            )
        for name in ("max_iter", "max_points", "n_pairs", "k_min", "k_max",
                     "exhaustive_stride_px", "round_turns"):
            value = getattr(self, name)
            _require(
                isinstance(value, int) and value >= 1,
                f"PlannerConfig.{name} must be an integer >= 1, got {value!r}",
            )
        _require(
            self.k_min <= self.k_max,
            f"PlannerConfig.k_min ({self.k_min}) must not exceed k_max ({self.k_max})",
        )
        _require(
            self.max_points >= 2 * self.k_max,
            f"PlannerConfig.max_points ({self.max_points}) must be at least 2 * k_max "
            f"({2 * self.k_max}) so every component can own points",
        )

    def replace(self, **changes: object) -> "PlannerConfig":
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)
