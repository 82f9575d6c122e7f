"""What the grasp planner returns: every candidate it judged, the mixture it
fitted per K, and the chosen grasp (:class:`GraspPlan`).

Plain dataclasses with ``to_dict`` for JSON; :func:`fgm_drake.plan_grasp`
fills them (``fgm_drake/search.py``), from the measurements of
``fgm_drake/scene.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from fgm_drake.geometry import SupportPlane
from fgm_drake.rectangle import GraspRectangle


@dataclass
class Candidate:
    """One grasping rectangle tried, with its verdict.

    Rules are checked in the paper's order and stop at the first failure:
    ``width_m`` is the rectangle's width at the object's top [m];
    ``top_height_m`` and ``fingertip_height_m`` are heights above the
    support plane [m];
    ``finger_overlap_px`` the object pixels under the finger strips (0 when
    not checked; at most ``max_finger_overlap`` of their area is allowed);
    ``quality`` is S(R), None when an earlier rule failed;
    ``rejected`` is None for a feasible candidate, else the reason;
    ``opening_m`` the opening its grasp would command [m], as judged (NaN
    where not measured: the plan's grasp carries the chosen one's; not in
    :meth:`to_dict`).
    """

    k: int
    component: int
    rectangle: GraspRectangle
    width_m: float
    quality: float | None
    finger_overlap_px: int
    top_height_m: float
    fingertip_height_m: float
    rejected: str | None
    opening_m: float = math.nan

    @property
    def feasible(self) -> bool:
        return self.rejected is None

    def to_dict(self) -> dict:
        return {
            "k": self.k,
            "component": self.component,
            "center_px": [float(c) for c in self.rectangle.center_px],
            "angle_rad": float(self.rectangle.angle_rad),
            "width_px": float(self.rectangle.width_px),
            "height_px": float(self.rectangle.height_px),
            "width_m": float(self.width_m),
            "quality": None if self.quality is None else float(self.quality),
            "finger_overlap_px": int(self.finger_overlap_px),
            "top_height_m": float(self.top_height_m),
            "fingertip_height_m": float(self.fingertip_height_m),
            "feasible": self.feasible,
            "rejected": self.rejected,
        }


@dataclass
class Grasp:
    """The chosen grasp: its rectangle and its 7-D gripper configuration.

    ``X_CG`` (4, 4) is the pose of the gripper tool frame G in the camera
    frame C [m]: origin between the fingertips, +z the approach direction
    (into the support surface), +y the closing direction. ``opening_m`` is
    the opening to command before closing [m].
    """

    candidate: Candidate
    X_CG: np.ndarray
    opening_m: float

    def to_dict(self) -> dict:
        rect = self.candidate.rectangle
        return {
            "k": self.candidate.k,
            "component": self.candidate.component,
            "center_px": [float(c) for c in rect.center_px],
            "angle_rad": float(rect.angle_rad),
            "width_px": float(rect.width_px),
            "height_px": float(rect.height_px),
            "width_m": float(self.candidate.width_m),
            "quality": float(self.candidate.quality),
            "opening_m": float(self.opening_m),
            "X_CG": self.X_CG.tolist(),
        }


@dataclass
class MixtureFit:
    """The fitted mixture for one K: (K,), (K, 2) [px], (K, 2, 2) [px^2]."""

    k: int
    weights: np.ndarray
    means: np.ndarray
    covariances: np.ndarray
    n_iter: int
    converged: bool

    def to_dict(self) -> dict:
        return {
            "k": self.k,
            "weights": self.weights.tolist(),
            "means_px": self.means.tolist(),
            "covariances_px2": self.covariances.tolist(),
            "iterations": self.n_iter,
            "converged": self.converged,
        }


@dataclass
class GraspPlan:
    """What the planner found, and everything it tried on the way.

    ``k`` is the K of the chosen grasp (the last K tried when none was
    found); ``timing_ms`` holds the time of each stage [ms].
    """

    found: bool
    k: int
    grasp: Grasp | None
    candidates: list[Candidate]
    fits: list[MixtureFit]
    support_plane: SupportPlane | None
    n_points: int
    reason: str
    timing_ms: dict[str, float] = field(default_factory=dict)

    @classmethod
    def nothing(cls, reason: str) -> GraspPlan:
        """A plan with no grasp and nothing tried, e.g. when no object is in view."""
        return cls(False, 0, None, [], [], None, 0, reason, {})

    @property
    def iterations(self) -> dict[int, int]:
        """EM iterations per K (0 for the closed form of K = 1)."""
        return {fit.k: fit.n_iter for fit in self.fits}

    def to_dict(self) -> dict:
        """JSON-ready data: numbers, lists, strings, booleans and None."""
        return {
            "found": self.found,
            "k": self.k,
            "reason": self.reason,
            "grasp": None if self.grasp is None else self.grasp.to_dict(),
            "candidates": [c.to_dict() for c in self.candidates],
            "iterations": {str(k): n for k, n in self.iterations.items()},
            "converged": {str(f.k): f.converged for f in self.fits},
            "mixtures": [f.to_dict() for f in self.fits],
            "support_plane": None
            if self.support_plane is None
            else {
                "normal_C": self.support_plane.normal_C.tolist(),
                "offset_m": float(self.support_plane.offset_m),
                "fitted": self.support_plane.fitted,
            },
            "n_points": self.n_points,
            "timing_ms": {name: float(ms) for name, ms in self.timing_ms.items()},
        }
