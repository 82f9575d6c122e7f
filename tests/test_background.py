"""The background view rendered once per station: the same images as a render."""

from pathlib import Path

import numpy as np
import pytest
from pydrake.geometry import ClippingRange, RenderCameraCore
from pydrake.math import RigidTransform
from pydrake.systems.sensors import CameraInfo

from fgm_drake.systems.background import boxes_outside, frustum_planes
from fgm_drake.systems.runner import TrialRunner
from fgm_drake.systems.scenario import load_scenario
from fgm_drake.systems.trial_records import TrialSpec
from fgm_drake.systems.trials import setup_trial

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def station():
    scenario = load_scenario(ROOT / "scenarios" / "paper.yaml", "default")
    return TrialRunner(scenario).station(TrialSpec("glue", 0, 0))


def _box(center, half_width=0.05):
    """The corners (1, 8, 3) of an axis-aligned cube in the camera frame [m]."""
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)])
    return (np.asarray(center) + half_width * signs)[None]


def test_a_box_is_unseen_only_wholly_outside_one_plane_of_the_frustum():
    core = RenderCameraCore("vtk", CameraInfo(640, 480, 525.0, 525.0, 320.0, 240.0),
                            ClippingRange(0.1, 5.0), RigidTransform())
    planes = frustum_planes(core, margin_px=4.0)
    assert not boxes_outside(_box([0.0, 0.0, 1.0]), planes)[0]      # in the middle
    assert boxes_outside(_box([0.0, 0.0, -1.0]), planes)[0]         # behind the camera
    assert boxes_outside(_box([0.0, 0.0, 6.0]), planes)[0]          # beyond the far plane
    assert not boxes_outside(_box([0.0, 0.0, 5.0]), planes)[0]      # across it
    # The image's right edge (u = 640 + 4 px) is at x = 324 / 525 z = 0.617 z:
    # at the box's far face (z = 1.05 m) x = 0.648 m.
    assert boxes_outside(_box([0.70, 0.0, 1.0]), planes)[0]        # x from 0.65 m
    assert not boxes_outside(_box([0.60, 0.0, 1.0]), planes)[0]    # across the edge
    # Below the image (y down): v = 484 px at y = 244 / 525 z, 0.488 m at 1.05 m.
    assert boxes_outside(_box([0.0, 0.54, 1.0]), planes)[0]
    assert not boxes_outside(_box([0.0, 0.45, 1.0]), planes)[0]


def _background_both_ways(station, setup, seed):
    """The setup's background view kept (label=False) and rendered (label=True)."""
    kept = station.capture_background(setup.context, seed, label=False)
    inputs = [station.GetInputPort(name).Eval(setup.context).data.copy()
              for name in ("segmenter.background_color_image",
                           "segmenter.background_depth_image")]
    rendered = station.capture_background(setup.context, seed, label=True)
    return kept, rendered, inputs


@pytest.mark.parametrize("renderers", [False, True])
def test_the_kept_background_is_the_render_with_each_trials_noise(station, renderers):
    # renderers=False: simulation contexts, rendered in the perception context.
    first = setup_trial(station, TrialSpec("glue", 0, 0), renderers=renderers)
    assert station._background.images(first.context) is not None
    for trial, seed in ((1, 11), (2, 12)):
        setup = setup_trial(station, TrialSpec("glue", 0, trial), renderers=renderers)
        assert station._background.moving_geometry_unseen(setup.context)
        kept, rendered, inputs = _background_both_ways(station, setup, seed)
        np.testing.assert_array_equal(kept.color, rendered.color)
        np.testing.assert_array_equal(kept.depth, rendered.depth)
        # The segmenter's inputs hold the same images.
        np.testing.assert_array_equal(inputs[0][..., :3], rendered.color)
        np.testing.assert_array_equal(inputs[1][..., 0], rendered.depth)
        # The noise is this view's own, not the first's.
        assert not np.array_equal(kept.depth, first.background.depth)
        assert rendered.label is not None and kept.label is None


def test_a_robot_in_view_is_rendered_not_kept(station):
    setup = setup_trial(station, TrialSpec("glue", 0, 1))
    context = setup.context
    # The gripper over the object, as at a grasp: in the camera's view.
    X_WG = station.X_WG(context)
    motion = station.grasp_motion(station.robot_positions(context), X_WG,
                                  setup.plan.grasp.opening_m)
    plant_context = station.plant.GetMyMutableContextFromRoot(context)
    station.plant.SetPositions(plant_context, station.robot,
                               motion.trajectory.value(motion.approach_end_s).ravel())
    assert not station._background.moving_geometry_unseen(context)
    kept, rendered, _ = _background_both_ways(station, setup, 5)
    np.testing.assert_array_equal(kept.color, rendered.color)
    np.testing.assert_array_equal(kept.depth, rendered.depth)
    home = station._background.images(context)[0].get_value().data[..., :3]
    # The arm shows: many pixels differ from the kept background.
    assert np.count_nonzero(np.any(rendered.color != home, axis=-1)) > 1000
