"""The Kinect v1 of the paper's experiments (Sect. 5.2), defined once.

Its intrinsics and its depth noise serve the synthetic scenes
(``fgm_drake/synthetic.py``), the scenario schema's defaults
(``systems/scenario.py``, which ``scenarios/paper.yaml`` leaves them to)
and the simulated sensor's noise (``systems/perception.py``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fgm_drake.camera import CameraIntrinsics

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


KINECT_V1_NOISE = KinectDepthNoiseModel()
