"""The Kinect v1 of the paper's experiments (Sect. 5.2), defined once.

Its intrinsics and its depth noise serve the synthetic scenes
(``fgm_drake/synthetic.py``), the scenario schema's defaults
(``systems/scenario.py``, which ``scenarios/paper.yaml`` leaves them to)
and the simulated sensor's noise (``systems/perception.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgm_drake import kernels
from fgm_drake.camera import CameraIntrinsics, valid_depth

# 640 x 480 px, fx = fy = 525 px, the principal point at the image centre.
KINECT_V1_INTRINSICS = CameraIntrinsics(525.0, 525.0, 319.5, 239.5, 640, 480)


@dataclass(frozen=True)
class KinectDepthNoiseModel:
    """Kinect v1 axial depth noise (Nguyen, Izadi & Lovell 2012):
    ``sigma = base + quadratic * (z - offset)^2`` [m] at depth ``z`` [m],
    then disparity quantisation in steps of ``quantization * z^2`` [m]."""

    # sigma at the offset distance [m].
    sigma_base_m: float = 0.0012
    # Growth of sigma with the square of distance [1/m].
    sigma_quadratic_per_m: float = 0.0019
    # Distance where sigma is smallest [m].
    sigma_offset_m: float = 0.4
    # Quantisation step per squared metre [1/m]; 0 = off.
    quantization_per_m: float = 0.00307

    def sigma_m(self, z_m: np.ndarray) -> np.ndarray:
        """Standard deviation of the noise [m] at depths ``z_m`` [m] (any shape)."""
        return self.sigma_base_m + self.sigma_quadratic_per_m * (
            np.asarray(z_m) - self.sigma_offset_m) ** 2

    def apply(self, depth_m: np.ndarray, normal: np.ndarray) -> np.ndarray:
        """A depth image (H, W) [m] with this noise, as (H, W) float32 [m]:
        ``normal`` (H, W) holds one standard normal draw per pixel. Invalid
        depths (0, NaN, inf) stay as they are. On the numba path one
        compiled pass (``_compiled.kinect_noise``, the same numbers)."""
        compiled = kernels.compiled()
        if compiled is not None:
            noisy = np.empty(depth_m.shape, np.float32)
            compiled.kinect_noise(depth_m, normal, self.sigma_base_m,
                                  self.sigma_quadratic_per_m, self.sigma_offset_m,
                                  self.quantization_per_m, noisy)
            return noisy
        depth = np.asarray(depth_m, dtype=np.float64)
        valid = valid_depth(depth)
        sigma = self.sigma_m(np.where(valid, depth, self.sigma_offset_m))
        noisy = depth + normal * sigma
        if self.quantization_per_m > 0:
            step = self.quantization_per_m * np.where(valid, depth, 1.0) ** 2
            noisy = np.round(noisy / step) * step
        return np.where(valid, noisy, depth).astype(np.float32)


KINECT_V1_NOISE = KinectDepthNoiseModel()
