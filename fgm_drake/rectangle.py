"""Ellipse to grasping rectangle (paper Sect. 4.1, Eq. 21-22).

The rectangle is centred on a component's mean. Its width (the gripper's
closing direction, the long side) lies along the minor axis ``v_2`` with
``width = f * 2 * sqrt(lambda_2)``; its height (the jaw length) lies along the
major axis ``v_1`` with ``height = height_ratio * width``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fgm_drake import kernels


@dataclass(frozen=True)
class GraspRectangle:
    """An oriented grasping rectangle in the image, in pixels and radians.

    ``angle_rad`` is the direction of the closing axis (the width side),
    measured from the image +u axis towards +v, in (-pi/2, pi/2].
    """

    center_px: tuple[float, float]
    angle_rad: float
    width_px: float
    height_px: float

    @property
    def closing_axis(self) -> np.ndarray:
        """Unit vector (2,) along the width, the direction the jaws close."""
        return np.array([math.cos(self.angle_rad), math.sin(self.angle_rad)])

    @property
    def jaw_axis(self) -> np.ndarray:
        """Unit vector (2,) along the height, the direction of the jaws."""
        return np.array([-math.sin(self.angle_rad), math.cos(self.angle_rad)])

    def widened(self, extra_px: float) -> GraspRectangle:
        """The same rectangle ``extra_px`` [px] wider (the jaws further apart)."""
        return GraspRectangle(self.center_px, self.angle_rad, self.width_px + extra_px,
                              self.height_px)

    def to_image(self, s: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Pixels (..., 2) of rectangle coordinates ``s`` along the closing
        axis and ``t`` along the jaws [px], both measured from the centre."""
        s = np.asarray(s, dtype=float)[..., None]
        t = np.asarray(t, dtype=float)[..., None]
        return np.asarray(self.center_px) + s * self.closing_axis + t * self.jaw_axis

    def to_local(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rectangle coordinates ``(s, t)`` [px] of pixels ``uv`` (..., 2)."""
        offset = np.asarray(uv, dtype=float) - np.asarray(self.center_px)
        return offset @ self.closing_axis, offset @ self.jaw_axis

    def corners(self) -> np.ndarray:
        """The four corners (4, 2) [px], going round."""
        hw, hh = self.width_px / 2.0, self.height_px / 2.0
        return self.to_image(np.array([-hw, hw, hw, -hw]), np.array([-hh, -hh, hh, hh]))

    def jaw_segments(self) -> np.ndarray:
        """The two short sides (2, 2, 2) [px], where the jaws stand."""
        hw, hh = self.width_px / 2.0, self.height_px / 2.0
        return np.stack(
            [
                self.to_image(np.array([-hw, -hw]), np.array([-hh, hh])),
                self.to_image(np.array([hw, hw]), np.array([-hh, hh])),
            ]
        )


def normalize_axis_angle(angle_rad: float) -> float:
    """An axis direction (sign-free) as an angle in (-pi/2, pi/2]."""
    angle = math.remainder(angle_rad, math.pi)
    return math.pi / 2 if angle == -math.pi / 2 else angle


def rectangle_from_gaussian(
    mean: np.ndarray,
    covariance: np.ndarray,
    width_scale: float = 2.5,
    height_ratio: float = 0.5,
) -> GraspRectangle:
    """Eq. 21-22: the grasping rectangle of one Gaussian.

    Parameters
    ----------
    mean : (2,) centre [px].
    covariance : (2, 2) covariance [px^2].
    width_scale : f of Eq. 21.
    height_ratio : height / width (Eq. 22 uses 1/2).
    """
    return rectangles_from_gaussians(np.asarray(mean, dtype=float)[None],
                                     np.asarray(covariance, dtype=float)[None],
                                     width_scale, height_ratio)[0]


def rectangles_from_gaussians(
    means: np.ndarray,
    covariances: np.ndarray,
    width_scale: float = 2.5,
    height_ratio: float = 0.5,
) -> list[GraspRectangle]:
    """:func:`rectangle_from_gaussian` of K Gaussians, means (K, 2) [px] and
    covariances (K, 2, 2) [px^2], with one eigendecomposition call (numpy
    decomposes each matrix as it would alone)."""
    compiled = kernels.compiled()
    if compiled is not None:
        minor = compiled.minor_axes(np.ascontiguousarray(covariances, dtype=float)).tolist()
    else:
        eigenvalues, eigenvectors = np.linalg.eigh(covariances)
        minor = [(value, ax, ay) for (value, _), ((ax, _), (ay, _)) in
                 zip(eigenvalues.tolist(), eigenvectors.tolist(), strict=True)]
    rectangles = []
    for (mx, my), (minor_variance, ax, ay) in zip(means.tolist(), minor, strict=True):
        width = width_scale * 2.0 * math.sqrt(max(minor_variance, 0.0))
        rectangles.append(GraspRectangle(
            center_px=(mx, my),
            angle_rad=normalize_axis_angle(math.atan2(ay, ax)),
            width_px=width,
            height_px=height_ratio * width,
        ))
    return rectangles


def axis_ratios(covariances: np.ndarray) -> np.ndarray:
    """sqrt(lambda_2 / lambda_1) (K,) of K covariances (K, 2, 2), with one
    eigenvalue call: 1 for a round Gaussian, whose minor axis is only
    noise, towards 0 for a long one."""
    eigenvalues = np.linalg.eigvalsh(covariances)
    minor, major = np.maximum(eigenvalues[:, 0], 0.0), eigenvalues[:, 1]
    return np.sqrt(np.divide(minor, major, out=np.ones_like(major), where=major > 0))


def turned_rectangles(
    rectangle: GraspRectangle,
    covariance: np.ndarray,
    turns: int,
    width_scale: float = 2.5,
    height_ratio: float = 0.5,
) -> list[GraspRectangle]:
    """The ``turns - 1`` rectangles of a Gaussian beside its Eq. 21-22
    ``rectangle``, about the same centre, their closing axes turned by
    ``j * pi / turns`` (j = 1..turns-1) [rad], each as wide as Eq. 21 makes
    it along its own axis: ``f * 2 * sqrt(a^T Sigma a)`` [px]. For a round
    Gaussian (a binder clip seen from above) the minor axis says nothing
    about the shape, so the closing direction is left to the rules and
    S(R) (paper Eq. 25) instead."""
    out = []
    for j in range(1, turns):
        angle = normalize_axis_angle(rectangle.angle_rad + j * math.pi / turns)
        axis = np.array([math.cos(angle), math.sin(angle)])
        width = width_scale * 2.0 * math.sqrt(max(float(axis @ covariance @ axis), 0.0))
        out.append(GraspRectangle(rectangle.center_px, angle, width, height_ratio * width))
    return out

@dataclass(frozen=True)
class RectangleBatch:
    """R grasping rectangles as arrays, to judge them together.

    ``centers_px`` (R, 2) [px]; ``angles_rad`` (R,) closing angles and their
    ``cos``, ``sin``; ``widths_px``, ``heights_px`` (R,) [px]. The axes are taken from
    ``math.cos``/``math.sin`` of each angle, as :class:`GraspRectangle` does,
    so both give the same pixels to the last bit.
    """

    centers_px: np.ndarray
    angles_rad: np.ndarray
    cos: np.ndarray
    sin: np.ndarray
    widths_px: np.ndarray
    heights_px: np.ndarray

    @classmethod
    def of(cls, rectangles: list[GraspRectangle]) -> RectangleBatch:
        return cls(
            np.array([r.center_px for r in rectangles], dtype=float).reshape(-1, 2),
            np.array([r.angle_rad for r in rectangles], dtype=float),
            np.array([math.cos(r.angle_rad) for r in rectangles]),
            np.array([math.sin(r.angle_rad) for r in rectangles]),
            np.array([r.width_px for r in rectangles], dtype=float),
            np.array([r.height_px for r in rectangles], dtype=float),
        )

    @classmethod
    def widths_of(cls, rect: GraspRectangle, widths_px: np.ndarray) -> RectangleBatch:
        """``rect`` at each width ``widths_px`` (R,) [px], its height kept (as
        :meth:`GraspRectangle.widened` gives them)."""
        n = widths_px.shape[0]
        return cls(np.tile(np.array(rect.center_px, dtype=float), (n, 1)),
                   np.full(n, rect.angle_rad), np.full(n, math.cos(rect.angle_rad)),
                   np.full(n, math.sin(rect.angle_rad)), np.asarray(widths_px, dtype=float),
                   np.full(n, rect.height_px))

    def repeated(self, times: int, widths_px: np.ndarray) -> RectangleBatch:
        """Each rectangle ``times`` times in a row, at widths ``widths_px``
        (R times,) [px], its height kept."""
        return RectangleBatch(np.repeat(self.centers_px, times, axis=0),
                              np.repeat(self.angles_rad, times), np.repeat(self.cos, times),
                              np.repeat(self.sin, times), widths_px,
                              np.repeat(self.heights_px, times))

    def __len__(self) -> int:
        return self.widths_px.shape[0]

    def to_image(self, s: np.ndarray, t: np.ndarray) -> np.ndarray:
        """Pixels (R, ..., 2) of rectangle coordinates ``s``, ``t`` (R, ...) [px]."""
        extra = (None,) * (np.ndim(s) - 1)
        cos = self.cos[(slice(None), *extra)]
        sin = self.sin[(slice(None), *extra)]
        out = np.empty((*np.shape(s), 2))
        # centre + s * closing_axis + t * jaw_axis, in GraspRectangle's order.
        out[..., 0] = self.centers_px[(slice(None), *extra, 0)] + s * cos + t * -sin
        out[..., 1] = self.centers_px[(slice(None), *extra, 1)] + s * sin + t * cos
        return out

    def to_local(self, uv: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Coordinates ``(s, t)`` (R, M) [px] of pixels ``uv``: (M, 2), the
        same pixels for every rectangle, or (R, M, 2), each rectangle its own."""
        uv = np.asarray(uv, dtype=float)
        if uv.ndim == 2:
            uv = uv[None]
        du = uv[..., 0] - self.centers_px[:, 0, None]
        dv = uv[..., 1] - self.centers_px[:, 1, None]
        cos, sin = self.cos[:, None], self.sin[:, None]
        return du * cos + dv * sin, du * -sin + dv * cos

    def along(self, uv: np.ndarray) -> np.ndarray:
        """Coordinate ``s`` (R, M) [px] along each closing axis of pixels
        ``uv`` (R, M, 2), rectangle ``r`` for its own pixels ``uv[r]``."""
        return ((uv[..., 0] - self.centers_px[:, 0, None]) * self.cos[:, None]
                + (uv[..., 1] - self.centers_px[:, 1, None]) * self.sin[:, None])

    def take(self, index: np.ndarray) -> RectangleBatch:
        """The rectangles at ``index`` (an integer array), as a batch."""
        return RectangleBatch(self.centers_px[index], self.angles_rad[index], self.cos[index],
                              self.sin[index], self.widths_px[index], self.heights_px[index])

    def rectangle(self, index: int) -> GraspRectangle:
        """Rectangle ``index`` as a :class:`GraspRectangle`."""
        return GraspRectangle((float(self.centers_px[index, 0]), float(self.centers_px[index, 1])),
                              float(self.angles_rad[index]), float(self.widths_px[index]),
                              float(self.heights_px[index]))
