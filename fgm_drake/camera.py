"""Pinhole camera model and back-projection (paper Eq. 1).

Camera frame C: +x right along image columns, +y down along image rows, +z
forward along the optical axis (the OpenCV and Drake convention).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics, in pixels.

    ``width`` and ``height`` are the image size [px]; they are optional, and
    when given, images are checked against them.
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int | None = None
    height: int | None = None

    def __post_init__(self) -> None:
        for name in ("fx", "fy", "cx", "cy"):
            value = getattr(self, name)
            if not isinstance(value, (int, float, np.floating, np.integer)) or not math.isfinite(
                value
            ):
                raise ValueError(
                    f"CameraIntrinsics.{name} must be a finite number, got {value!r}"
                )
        if self.fx <= 0 or self.fy <= 0:
            raise ValueError(
                f"CameraIntrinsics focal lengths must be > 0 px, got fx={self.fx}, fy={self.fy}"
            )
        for name in ("width", "height"):
            value = getattr(self, name)
            if value is not None and (not isinstance(value, (int, np.integer)) or value <= 0):
                raise ValueError(f"CameraIntrinsics.{name} must be a positive integer or None")

    @classmethod
    def from_string(cls, text: str) -> CameraIntrinsics:
        """Parses ``"fx,fy,cx,cy"`` (pixels), as the command line takes it."""
        parts = [p.strip() for p in text.split(",")]
        if len(parts) != 4:
            raise ValueError(
                f"intrinsics must be four comma-separated numbers fx,fy,cx,cy, got {text!r}"
            )
        try:
            fx, fy, cx, cy = (float(p) for p in parts)
        except ValueError:
            raise ValueError(
                f"intrinsics must be four comma-separated numbers fx,fy,cx,cy, got {text!r}"
            ) from None
        return cls(fx, fy, cx, cy)

    def check_image_shape(self, shape: tuple[int, ...], what: str) -> None:
        """Raises ValueError when an image (``shape`` (H, W, ...)) does not
        have this camera's size; warns when its principal point lies
        outside it, which a crop with shifted intrinsics may do but
        intrinsics of another resolution also do (every back-projected point
        then off by the difference)."""
        height, width = shape[:2]
        if self.width is not None and self.height is not None:
            if (height, width) != (self.height, self.width):
                raise ValueError(
                    f"{what} is {width}x{height} px but the intrinsics are for "
                    f"{self.width}x{self.height} px"
                )
        if not (0.0 <= self.cx <= width and 0.0 <= self.cy <= height):
            warnings.warn(
                f"the principal point (cx, cy) = ({self.cx:g}, {self.cy:g}) px lies outside "
                f"the {width}x{height} px image ({what}): unless it is a crop with shifted "
                "intrinsics, give the camera's intrinsics at this image size (fx, fy, cx, cy "
                "scale with the image)", UserWarning, stacklevel=4)

    def rays(self, uv: np.ndarray) -> np.ndarray:
        """Ray directions with z = 1 through pixels ``uv`` (N, 2) [px] -> (N, 3)."""
        uv = np.asarray(uv, dtype=float)
        out = np.empty((uv.shape[0], 3))
        out[:, 0] = (uv[:, 0] - self.cx) / self.fx
        out[:, 1] = (uv[:, 1] - self.cy) / self.fy
        out[:, 2] = 1.0
        return out

    def project(self, p_C: np.ndarray) -> np.ndarray:
        """Pixels (N, 2) [px] of camera-frame points ``p_C`` (N, 3) [m] with z > 0."""
        p_C = np.asarray(p_C, dtype=float)
        return np.stack(
            [
                self.fx * p_C[:, 0] / p_C[:, 2] + self.cx,
                self.fy * p_C[:, 1] / p_C[:, 2] + self.cy,
            ],
            axis=1,
        )


def valid_depth(depth: np.ndarray) -> np.ndarray:
    """Bool mask of usable depth: finite and > 0 (sensor holes are 0, NaN or inf)."""
    return np.isfinite(depth) & (depth > 0)


def back_project(depth: np.ndarray, intrinsics: CameraIntrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Eq. 1: every pixel of a depth image to a camera-frame point.

    Parameters
    ----------
    depth : (H, W) float array, metres along the optical axis.
    intrinsics : the camera.

    Returns
    -------
    points : (H, W, 3) float array, metres, ``x = d (u - cx) / fx``,
        ``y = d (v - cy) / fy``, ``z = d``; NaN where depth is invalid.
    valid : (H, W) bool array, True where depth is usable.
    """
    depth = np.asarray(depth, dtype=float)
    if depth.ndim != 2:
        raise ValueError(f"depth must be a 2-D (H, W) array in metres, got shape {depth.shape}")
    valid = valid_depth(depth)
    d = np.where(valid, depth, np.nan)
    height, width = depth.shape
    u = np.arange(width, dtype=float)
    v = np.arange(height, dtype=float)
    points = np.empty((height, width, 3))
    points[..., 0] = d * ((u - intrinsics.cx) / intrinsics.fx)[None, :]
    points[..., 1] = d * ((v - intrinsics.cy) / intrinsics.fy)[:, None]
    points[..., 2] = d
    return points, valid


def back_project_pixels(
    uv: np.ndarray, depth_m: np.ndarray, intrinsics: CameraIntrinsics
) -> np.ndarray:
    """Eq. 1 for chosen pixels: ``uv`` (N, 2) [px] at depths (N,) [m] -> (N, 3) [m]."""
    return intrinsics.rays(uv) * np.asarray(depth_m, dtype=float)[:, None]
