"""The compiled loops over whole images (``fgm_drake.kernels``, the
contract in ``fgm_drake/_compiled.py``): the RGB-D foreground of the
segmentation (``fgm_drake/segmentation.py``) and the simulated Kinect's
depth noise (``fgm_drake/kinect.py``). They call no loop of another file.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def kinect_noise(depth: np.ndarray, normal: np.ndarray, sigma_base_m: float,
                 sigma_quadratic_per_m: float, sigma_offset_m: float,
                 quantization_per_m: float, out: np.ndarray) -> None:
    """``kinect.KinectDepthNoiseModel.apply`` in one pass: writes into
    ``out`` (H, W) float32 the depth (H, W) [m] with the axial noise of the
    standard normal draws ``normal`` (H, W), quantised, where the depth is
    valid (finite, > 0), and the depth as it is elsewhere; numpy's numbers
    to the last bit (the same operations in float64, then rounded to
    float32)."""
    height, width = depth.shape
    for r in range(height):
        for c in range(width):
            z = np.float64(depth[r, c])
            if not (np.isfinite(z) and z > 0):
                out[r, c] = depth[r, c]
                continue
            sigma = sigma_base_m + sigma_quadratic_per_m * (z - sigma_offset_m) ** 2
            noisy = z + normal[r, c] * sigma
            if quantization_per_m > 0:
                step = quantization_per_m * z ** 2
                noisy = np.rint(noisy / step) * step
            out[r, c] = np.float32(noisy)


@numba.njit(cache=True, nogil=True)
def rgbd_foreground(color: np.ndarray, background_color: np.ndarray, depth: np.ndarray,
                    background_depth: np.ndarray, channel_scale: np.float32,
                    color_weight_sq: np.float32, depth_weight_sq: np.float32,
                    depth_scale_m: np.float32, threshold: np.float32
                    ) -> tuple[np.ndarray, int, int]:
    """``segmentation._foreground`` for RGB-D (Eq. 3) in one pass: the
    (H, W) bool pixels whose weighted distance from the background exceeds
    ``threshold``, from uint8 (H, W, 3) colour images and float32 (H, W)
    depths [m]; with how many pixels of ``depth`` and of
    ``background_depth`` are valid (finite, > 0). numpy's float32 numbers
    to the last bit: each channel scaled by ``channel_scale`` (1 / 255),
    the squared differences summed in channel order, the height change
    divided by ``depth_scale_m`` and capped at 1 where both depths are
    valid, ``sqrt(color_weight_sq * colour + depth_weight_sq * depth^2)``."""
    height, width = depth.shape
    foreground = np.empty((height, width), np.bool_)
    n_valid, n_background_valid = 0, 0
    one = np.float32(1.0)
    for r in range(height):
        for c in range(width):
            color_sq = np.float32(0.0)
            for k in range(3):
                difference = (np.float32(color[r, c, k]) * channel_scale
                              - np.float32(background_color[r, c, k]) * channel_scale)
                color_sq += difference * difference
            z, z_background = depth[r, c], background_depth[r, c]
            valid = np.isfinite(z) and z > 0
            background_valid = np.isfinite(z_background) and z_background > 0
            n_valid += valid
            n_background_valid += background_valid
            depth_term = np.float32(0.0)
            if valid and background_valid:
                depth_term = min(abs(z_background - z) / depth_scale_m, one)
            weighted_sq = color_weight_sq * color_sq + depth_weight_sq * (depth_term * depth_term)
            foreground[r, c] = np.sqrt(weighted_sq) > threshold
    return foreground, n_valid, n_background_valid
