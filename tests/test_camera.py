import math

import numpy as np
import pytest

from fgm_drake import CameraIntrinsics, back_project
from fgm_drake.camera import back_project_pixels


def test_back_projection_matches_hand_computed_points():
    k = CameraIntrinsics(fx=500.0, fy=400.0, cx=2.0, cy=1.0)
    depth = np.zeros((3, 5))
    depth[0, 0] = 1.0  # u=0, v=0
    depth[2, 4] = 2.0  # u=4, v=2
    depth[1, 2] = 0.5  # the principal point
    points, valid = back_project(depth, k)
    # x = d (u - cx) / fx, y = d (v - cy) / fy, z = d
    np.testing.assert_allclose(points[0, 0], [1.0 * (0 - 2) / 500, 1.0 * (0 - 1) / 400, 1.0])
    np.testing.assert_allclose(points[2, 4], [2.0 * (4 - 2) / 500, 2.0 * (2 - 1) / 400, 2.0])
    np.testing.assert_allclose(points[1, 2], [0.0, 0.0, 0.5])
    assert valid.sum() == 3


def test_invalid_depth_never_becomes_a_point():
    k = CameraIntrinsics(525, 525, 1.0, 1.0)
    depth = np.array([[0.0, np.nan, np.inf], [-1.0, 1.0, 2.0]])
    points, valid = back_project(depth, k)
    assert valid.tolist() == [[False, False, False], [False, True, True]]
    assert np.isnan(points[~valid]).all()
    assert np.isfinite(points[valid]).all()


def test_pixels_and_projection_round_trip():
    k = CameraIntrinsics(525, 525, 319.5, 239.5)
    uv = np.array([[10.0, 20.0], [600.0, 400.0]])
    p = back_project_pixels(uv, np.array([0.8, 1.3]), k)
    np.testing.assert_allclose(k.project(p), uv)
    np.testing.assert_allclose(p[:, 2], [0.8, 1.3])


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"fx": math.nan, "fy": 1, "cx": 0, "cy": 0}, "fx must be a finite number"),
        ({"fx": 1, "fy": 1, "cx": math.inf, "cy": 0}, "cx must be a finite number"),
        ({"fx": -1, "fy": 1, "cx": 0, "cy": 0}, "focal lengths must be > 0"),
    ],
)
def test_bad_intrinsics_are_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        CameraIntrinsics(**kwargs)


def test_intrinsics_from_string():
    assert CameraIntrinsics.from_string("525, 525,319.5,239.5") == CameraIntrinsics(
        525, 525, 319.5, 239.5
    )
    with pytest.raises(ValueError, match="four comma-separated numbers"):
        CameraIntrinsics.from_string("525,525,319.5")
    with pytest.raises(ValueError, match="four comma-separated numbers"):
        CameraIntrinsics.from_string("a,b,c,d")
    with pytest.raises(ValueError, match="finite"):
        CameraIntrinsics.from_string("nan,525,1,1")
