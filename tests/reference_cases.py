"""The fixed views and settings of the reference-plan test.

Views: the bundled RGB-D example, synthetic shapes from ``fgm_drake.synthetic``
and simulated Kinect views stored in ``tests/data/sim_views.npz`` (rendered
once with the Drake station by ``tools/record_reference_plans.py``). Each view
is planned under several settings; the plans recorded before the planner was
vectorised are in ``tests/data/reference_plans.json``. Used by
``tests/test_reference_plans.py`` and by the recording tool.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from fgm_drake import CameraIntrinsics, GripperSpec, PlannerConfig, segment
from fgm_drake.io import read_color, read_depth

DATA = Path(__file__).resolve().parent / "data"
SIM_VIEWS = DATA / "sim_views.npz"
REFERENCE_PLANS = DATA / "reference_plans.json"
# Simulated views are stored cropped to the mask plus this margin [px]; the
# planner reads at most max(16, 3 sigma + 2) px beyond the mask.
SIM_CROP_MARGIN_PX = 32

# Synthetic shapes: (name, render keyword arguments).
SYNTHETIC = (
    ("ellipse", {"yaw_rad": 0.4, "depth_noise": True, "seed": 1}),
    ("ring", {"depth_noise": True, "seed": 12}),
    ("ring", {"tilt_rad": 0.3, "yaw_rad": 0.7, "x_m": 0.02, "depth_noise": True, "seed": 5}),
    ("glue", {"tilt_rad": 0.44, "x_m": 0.02, "yaw_rad": 0.5, "depth_noise": True, "seed": 11}),
    ("hammer", {"yaw_rad": -1.1, "tilt_rad": 0.2, "depth_noise": True, "seed": 3}),
    ("pliers", {"yaw_rad": 0.9, "depth_noise": True, "seed": 4}),
    ("scissors", {"yaw_rad": 2.0, "tilt_rad": 0.1, "depth_noise": True, "seed": 6}),
    ("L", {"depth_noise": True, "seed": 13}),
    ("T", {"depth_noise": True, "seed": 13}),
    ("wide_disc", {"depth_noise": True, "seed": 7}),
)

# Settings every view is planned with: (name, PlannerConfig changes, gripper changes).
SETTINGS = (
    ("default", {}, {}),
    ("em", {"mixture": "em"}, {}),
    ("narrow", {}, {"max_opening_m": 0.05}),
)
# Extra settings tried on a few views only, to cover the other code paths.
EXTRA_SETTINGS = (
    ("split", {"init": "split"}, {"max_opening_m": 0.05}),
    ("segment", {"contact_model": "segment"}, {}),
    ("pixels", {"finger_check": "pixels"}, {}),
    ("pairs1", {"n_pairs": 1}, {}),
)
EXTRA_VIEWS = ("example/tape", "synthetic/ring/1", "sim/tape/0", "sim/scissors/0")
EXHAUSTIVE_VIEWS = ("synthetic/ellipse/0",)


@dataclass
class View:
    """A mask (H, W) bool and depth (H, W) float [m] with their camera, and
    the planner and gripper settings they are planned with by default."""

    name: str
    mask: np.ndarray
    depth: np.ndarray
    intrinsics: CameraIntrinsics
    config: PlannerConfig
    gripper: GripperSpec


def example_view() -> View:
    from fgm_drake.cli import example_dir

    folder = example_dir()
    camera = json.loads((folder / "camera.json").read_text())
    config = PlannerConfig()
    depth = read_depth(folder / "depth.png", camera["depth_scale"])
    mask = segment(read_color(folder / "color.png"), depth,
                   read_color(folder / "background_color.png"),
                   read_depth(folder / "background_depth.png", camera["depth_scale"]), config)
    intrinsics = CameraIntrinsics(camera["fx"], camera["fy"], camera["cx"], camera["cy"])
    return View("example/tape", mask, depth, intrinsics, config, GripperSpec())


def synthetic_views() -> Iterator[View]:
    from fgm_drake.synthetic import render

    counts: dict[str, int] = {}
    for shape, kwargs in SYNTHETIC:
        index = counts.get(shape, 0)
        counts[shape] = index + 1
        scene = render(shape, **kwargs)
        mask = segment(scene.color, scene.depth, scene.background_color, scene.background_depth)
        yield View(f"synthetic/{shape}/{index}", mask, scene.depth, scene.intrinsics,
                   PlannerConfig(), GripperSpec())


def sim_views() -> Iterator[View]:
    """The stored simulated views, with the scenario's planner and gripper."""
    with np.load(SIM_VIEWS) as data:
        names = [str(n) for n in data["names"]]
        config = PlannerConfig(**json.loads(str(data["planner_config"])))
        gripper = GripperSpec(**json.loads(str(data["gripper"])))
        for i, name in enumerate(names):
            fx, fy, cx, cy, width, height = data[f"{i}/camera"]
            u0, v0 = (int(x) for x in data[f"{i}/origin"])
            crop_mask, crop_depth = data[f"{i}/mask"], data[f"{i}/depth"]
            mask = np.zeros((int(height), int(width)), bool)
            depth = np.zeros((int(height), int(width)), np.float32)
            h, w = crop_mask.shape
            mask[v0:v0 + h, u0:u0 + w] = crop_mask
            depth[v0:v0 + h, u0:u0 + w] = crop_depth
            intrinsics = CameraIntrinsics(float(fx), float(fy), float(cx), float(cy),
                                          int(width), int(height))
            yield View(name, mask, depth, intrinsics, config, gripper)


def all_views() -> list[View]:
    return [example_view(), *synthetic_views(), *sim_views()]


def cases(views: list[View]) -> Iterator[tuple[str, View, PlannerConfig, GripperSpec]]:
    """Every (case name, view, config, gripper) of the reference set."""
    for view in views:
        settings = list(SETTINGS)
        if view.name in EXTRA_VIEWS:
            settings += EXTRA_SETTINGS
        if view.name in EXHAUSTIVE_VIEWS:
            settings.append(("exhaustive", {"search": "exhaustive"}, {}))
        for setting, config_changes, gripper_changes in settings:
            config = view.config.replace(**config_changes)
            gripper = GripperSpec(**{**view.gripper.__dict__, **gripper_changes})
            yield f"{view.name}:{setting}", view, config, gripper


def plan_record(plan) -> dict:
    """What a plan is compared on: its dict without the timings."""
    record = plan.to_dict()
    record.pop("timing_ms")
    return record
