"""Synthetic RGB-D scenes of flat objects on a table, with known answers.

A pinhole camera looks at a table (the world plane z = 0) from above, straight
down or tilted. An object is a footprint (a 2-D shape in metres on the table)
extruded to a height; each pixel's ray meets the object's top face or the
table. The scene comes with its background pair, its true mask, optional
shadows (colour change, no depth change), Kinect-like depth noise and
low-contrast colours, which is what tests and benchmarks need: segmentation
and planning against ground truth without a simulator. This is not a
renderer: side walls are not drawn (fine for views within ~30 degrees of
straight down).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import cv2
import numpy as np

from fgm_drake.camera import CameraIntrinsics
from fgm_drake.kinect import KINECT_V1_INTRINSICS, KINECT_V1_NOISE

# Footprints are drawn on a metric grid of this resolution [m per cell] ...
_GRID_RESOLUTION_M = 0.00025
# ... covering this half-extent around the object's origin [m].
_GRID_HALF_EXTENT_M = 0.16

# The paper's camera (the name tests and benchmarks import).
KINECT = KINECT_V1_INTRINSICS


# A footprint draws itself into a uint8 grid given a metres -> cells mapping.
Drawer = Callable[[np.ndarray, Callable[[np.ndarray], np.ndarray]], None]


def polygon(points_m: list[tuple[float, float]]) -> Drawer:
    """The polygon with corners ``points_m`` [(x, y) in m on the table]."""

    def draw(grid: np.ndarray, to_cells: Callable[[np.ndarray], np.ndarray]) -> None:
        cells = np.rint(to_cells(np.asarray(points_m, dtype=float))).astype(np.int32)
        cv2.fillPoly(grid, [cells], 1)

    return draw


def box(cx: float, cy: float, length: float, width: float, yaw: float = 0.0) -> Drawer:
    """A rectangle centred at ``(cx, cy)`` [m], ``length`` along x and ``width``
    along y [m] before turning by ``yaw`` [rad]."""
    c, s = math.cos(yaw), math.sin(yaw)
    corners = []
    for dx, dy in ((-1, -1), (1, -1), (1, 1), (-1, 1)):
        x, y = dx * length / 2, dy * width / 2
        corners.append((cx + c * x - s * y, cy + s * x + c * y))
    return polygon(corners)


def ellipse(cx: float, cy: float, a: float, b: float, yaw: float = 0.0) -> Drawer:
    """An ellipse centred at ``(cx, cy)`` [m] with half-axes ``a`` along x and
    ``b`` along y [m] before turning by ``yaw`` [rad]."""
    t = np.linspace(0, 2 * math.pi, 180, endpoint=False)
    c, s = math.cos(yaw), math.sin(yaw)
    x, y = a * np.cos(t), b * np.sin(t)
    return polygon(list(zip(cx + c * x - s * y, cy + s * x + c * y, strict=True)))


def hole(drawer: Drawer) -> Drawer:
    """What ``drawer`` draws, cut out of the parts drawn before it."""

    def draw(grid: np.ndarray, to_cells: Callable[[np.ndarray], np.ndarray]) -> None:
        cut = np.zeros_like(grid)
        drawer(cut, to_cells)
        grid[cut > 0] = 0

    return draw


@dataclass(frozen=True)
class Footprint:
    """An object's shape on the table: drawn parts (later ones may cut holes),
    its height [m] and RGB colour (0-255)."""

    name: str
    parts: tuple[Drawer, ...]
    height_m: float
    color_rgb: tuple[int, int, int]


def footprint(name: str) -> Footprint:
    """The named test and benchmark shapes, sized like the paper's objects.

    ``ellipse``, ``ring`` (tape roll), ``stick`` (screwdriver), ``glue``,
    ``mouse``, ``hammer``, ``pliers``, ``scissors``, ``L``, ``T``,
    ``wide_disc`` (wider than the gripper everywhere).
    """
    shapes: dict[str, Footprint] = {
        "ellipse": Footprint("ellipse", (ellipse(0, 0, 0.06, 0.02),), 0.03, (200, 40, 40)),
        "ring": Footprint(
            "ring",
            (ellipse(0, 0, 0.05, 0.05), hole(ellipse(0, 0, 0.037, 0.037))),
            0.03,
            (230, 200, 60),
        ),
        "stick": Footprint(
            "stick",
            (box(-0.05, 0, 0.09, 0.028), box(0.05, 0, 0.11, 0.007)),
            0.028,
            (220, 60, 30),
        ),
        "glue": Footprint("glue", (box(0, 0, 0.10, 0.026),), 0.026, (40, 90, 200)),
        "mouse": Footprint("mouse", (ellipse(0, 0, 0.055, 0.030),), 0.035, (50, 50, 55)),
        "hammer": Footprint(
            "hammer",
            (box(0.0, 0, 0.26, 0.025), box(0.125, 0, 0.03, 0.11)),
            0.03,
            (120, 70, 40),
        ),
        "pliers": Footprint(
            "pliers",
            (
                box(-0.035, 0.016, 0.11, 0.016, yaw=-0.25),
                box(-0.035, -0.016, 0.11, 0.016, yaw=0.25),
                box(0.045, 0, 0.06, 0.022),
            ),
            0.015,
            (200, 30, 30),
        ),
        "scissors": Footprint(
            "scissors",
            (
                ellipse(-0.06, 0.025, 0.026, 0.02),
                hole(ellipse(-0.06, 0.025, 0.016, 0.011)),
                ellipse(-0.06, -0.025, 0.026, 0.02),
                hole(ellipse(-0.06, -0.025, 0.016, 0.011)),
                box(-0.02, 0.012, 0.04, 0.01, yaw=-0.3),
                box(-0.02, -0.012, 0.04, 0.01, yaw=0.3),
                box(0.05, 0, 0.10, 0.016),
            ),
            0.012,
            (30, 120, 200),
        ),
        "L": Footprint(
            "L",
            (box(0, 0, 0.16, 0.03), box(-0.065, 0.065, 0.03, 0.16)),
            0.03,
            (60, 160, 60),
        ),
        "T": Footprint(
            "T",
            (box(0, 0, 0.18, 0.03), box(0, -0.08, 0.03, 0.16)),
            0.03,
            (160, 60, 160),
        ),
        "wide_disc": Footprint(
            "wide_disc", (ellipse(0, 0, 0.11, 0.11),), 0.03, (90, 90, 200)
        ),
    }
    if name not in shapes:
        raise ValueError(f"unknown synthetic shape {name!r}; choose from {sorted(shapes)}")
    return shapes[name]


@dataclass
class SyntheticScene:
    """One view with and without the object.

    Images are (H, W, 3) uint8 RGB and (H, W) float32 depth [m];
    ``true_mask`` (H, W) bool marks pixels whose ray meets the object.
    ``X_WC`` (4, 4) is the camera's pose in the table frame W [m].
    """

    color: np.ndarray
    depth: np.ndarray
    background_color: np.ndarray
    background_depth: np.ndarray
    true_mask: np.ndarray
    intrinsics: CameraIntrinsics
    X_WC: np.ndarray


def camera_pose(distance_m: float, tilt_rad: float) -> np.ndarray:
    """``X_WC`` of a camera ``distance_m`` from the table origin, looking at
    it, tilted ``tilt_rad`` from straight down towards -y."""
    p_WC = np.array([0.0, -distance_m * math.sin(tilt_rad), distance_m * math.cos(tilt_rad)])
    z = -p_WC / np.linalg.norm(p_WC)
    x = np.array([1.0, 0.0, 0.0])
    y = np.cross(z, x)
    X_WC = np.eye(4)
    X_WC[:3, :3] = np.column_stack([x, y, z])
    X_WC[:3, 3] = p_WC
    return X_WC


def _footprint_grid(fp: Footprint) -> np.ndarray:
    """The footprint drawn on the metric grid, (cells, cells) uint8 indexed [x, y]."""
    cells = int(round(2 * _GRID_HALF_EXTENT_M / _GRID_RESOLUTION_M))

    def to_cells(points_m: np.ndarray) -> np.ndarray:
        return (points_m + _GRID_HALF_EXTENT_M) / _GRID_RESOLUTION_M

    grid = np.zeros((cells, cells), np.uint8)
    for part in fp.parts:
        part(grid, to_cells)
    return grid.T


def _image_size(intrinsics: CameraIntrinsics) -> tuple[int, int]:
    """``(width, height)`` [px] of the image: the camera's, or the Kinect's
    when the intrinsics give none."""
    return intrinsics.width or KINECT.width, intrinsics.height or KINECT.height


def _rays_W(intrinsics: CameraIntrinsics, X_WC: np.ndarray) -> np.ndarray:
    """Each pixel's ray direction in the table frame (z_C = 1), (H, W, 3)."""
    width, height = _image_size(intrinsics)
    u, v = np.meshgrid(np.arange(width, dtype=float), np.arange(height, dtype=float))
    rays_C = np.stack(
        [
            (u - intrinsics.cx) / intrinsics.fx,
            (v - intrinsics.cy) / intrinsics.fy,
            np.ones_like(u),
        ],
        axis=-1,
    )
    return rays_C @ X_WC[:3, :3].T


def _footprint_hits(
    grid: np.ndarray,
    rays_W: np.ndarray,
    p_WC: np.ndarray,
    plane_height_m: float,
    x_m: float,
    y_m: float,
    yaw_rad: float,
    offset_m: tuple[float, float] = (0.0, 0.0),
) -> tuple[np.ndarray, np.ndarray]:
    """Where each ray meets the plane ``z = plane_height_m`` inside the
    footprint ``grid`` placed at ``(x_m, y_m, yaw_rad)``: (H, W) bool hits and
    (H, W) ray parameters t (the camera-frame depth [m])."""
    cells = grid.shape[0]
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    t = (plane_height_m - p_WC[2]) / rays_W[..., 2]
    px = p_WC[0] + t * rays_W[..., 0] - x_m - offset_m[0]
    py = p_WC[1] + t * rays_W[..., 1] - y_m - offset_m[1]
    # Into the object's own frame.
    ox, oy = c * px + s * py, -s * px + c * py
    ix = np.floor((ox + _GRID_HALF_EXTENT_M) / _GRID_RESOLUTION_M).astype(np.int64)
    iy = np.floor((oy + _GRID_HALF_EXTENT_M) / _GRID_RESOLUTION_M).astype(np.int64)
    inside = (ix >= 0) & (ix < cells) & (iy >= 0) & (iy < cells)
    hit = np.zeros(t.shape, dtype=bool)
    hit[inside] = grid[ix[inside], iy[inside]] > 0
    return hit, t


def _with_noise(rng: np.random.Generator, color_noise: float, depth_noise: bool):
    """``(noisy_color, noisy_depth)``: functions adding per-pixel colour noise
    of standard deviation ``color_noise`` (0-255 units) to uint8 images and,
    when ``depth_noise``, Kinect-like axial noise to float32 depth [m], both
    drawn from ``rng`` in call order."""

    def noisy_color(image: np.ndarray) -> np.ndarray:
        noise = rng.normal(0.0, color_noise, image.shape) if color_noise > 0 else 0.0
        return np.clip(np.rint(image + noise), 0, 255).astype(np.uint8)

    def noisy_depth(image: np.ndarray) -> np.ndarray:
        image = image.astype(np.float32)
        if not depth_noise:
            return image
        noise = rng.normal(0.0, 1.0, image.shape) * KINECT_V1_NOISE.sigma_m(image)
        return (image + noise).astype(np.float32)

    return noisy_color, noisy_depth


def render(
    shape: str | Footprint,
    *,
    x_m: float = 0.0,
    y_m: float = 0.0,
    yaw_rad: float = 0.0,
    distance_m: float = 0.8,
    tilt_rad: float = 0.0,
    intrinsics: CameraIntrinsics = KINECT,
    table_rgb: tuple[int, int, int] = (150, 150, 150),
    color_rgb: tuple[int, int, int] | None = None,
    shadow_offset_m: tuple[float, float] | None = None,
    shadow_darkening: float = 0.55,
    depth_noise: bool = False,
    color_noise: float = 2.0,
    seed: int = 0,
) -> SyntheticScene:
    """Renders ``shape`` at ``(x_m, y_m, yaw_rad)`` on the table.

    ``shadow_offset_m`` casts a shadow: the footprint shifted by that vector
    [m], darkened by ``shadow_darkening`` on the table only.
    ``color_noise`` is the standard deviation of per-pixel colour noise
    (0-255 units); ``depth_noise`` adds Kinect-like axial noise.
    """
    fp = footprint(shape) if isinstance(shape, str) else shape
    rng = np.random.default_rng(seed)
    grid = _footprint_grid(fp)
    width, height = _image_size(intrinsics)
    X_WC = camera_pose(distance_m, tilt_rad)
    rays_W = _rays_W(intrinsics, X_WC)

    def footprint_at(plane_height: float, offset: tuple[float, float] = (0.0, 0.0)):
        return _footprint_hits(
            grid, rays_W, X_WC[:3, 3], plane_height, x_m, y_m, yaw_rad, offset
        )

    on_object, t_top = footprint_at(fp.height_m)
    _, t_table = footprint_at(0.0)
    background_depth = t_table.astype(np.float32)
    depth = np.where(on_object, t_top, t_table).astype(np.float32)

    table = np.broadcast_to(np.asarray(table_rgb, dtype=float), (height, width, 3))
    object_rgb = np.asarray(color_rgb or fp.color_rgb, dtype=float)
    background = table.copy()
    color = np.where(on_object[..., None], object_rgb, table)
    if shadow_offset_m is not None:
        in_shadow, _ = footprint_at(0.0, shadow_offset_m)
        color = np.where((in_shadow & ~on_object)[..., None], color * shadow_darkening, color)

    noisy_color, noisy_depth = _with_noise(rng, color_noise, depth_noise)
    return SyntheticScene(
        color=noisy_color(color),
        depth=noisy_depth(depth),
        background_color=noisy_color(background),
        background_depth=noisy_depth(background_depth),
        true_mask=on_object,
        intrinsics=intrinsics,
        X_WC=X_WC,
    )


@dataclass(frozen=True)
class Placement:
    """One object of a several-object scene: a shape at ``(x_m, y_m)`` [m]
    on the table, turned ``yaw_rad`` [rad]; ``height_m`` [m] and
    ``color_rgb`` (0-255) override the shape's own when given."""

    shape: str | Footprint
    x_m: float = 0.0
    y_m: float = 0.0
    yaw_rad: float = 0.0
    height_m: float | None = None
    color_rgb: tuple[int, int, int] | None = None


@dataclass
class SyntheticMultiScene:
    """One view of several objects and the view of the empty table.

    Images are (H, W, 3) uint8 RGB and (H, W) float32 depth [m];
    ``true_labels`` (H, W) int32 holds ``i + 1`` where the ray first meets
    the top face of ``placements[i]`` and 0 on the table. ``X_WC`` (4, 4) is
    the camera's pose in the table frame W [m].
    """

    color: np.ndarray
    depth: np.ndarray
    background_color: np.ndarray
    background_depth: np.ndarray
    true_labels: np.ndarray
    intrinsics: CameraIntrinsics
    X_WC: np.ndarray
    placements: tuple[Placement, ...]


def render_objects(
    placements: list[Placement] | tuple[Placement, ...],
    *,
    distance_m: float = 0.8,
    tilt_rad: float = 0.0,
    intrinsics: CameraIntrinsics = KINECT,
    table_rgb: tuple[int, int, int] = (150, 150, 150),
    depth_noise: bool = False,
    color_noise: float = 2.0,
    seed: int = 0,
) -> SyntheticMultiScene:
    """Renders several objects on the table; where the top faces of two
    overlap in the image, the one nearer the camera is seen (as for objects
    that touch at different heights). Side walls are not drawn, as in
    :func:`render`; noise parameters are those of :func:`render`.
    """
    rng = np.random.default_rng(seed)
    width, height = _image_size(intrinsics)
    X_WC = camera_pose(distance_m, tilt_rad)
    rays_W = _rays_W(intrinsics, X_WC)
    _, t_table = _footprint_hits(
        np.zeros((1, 1), np.uint8), rays_W, X_WC[:3, 3], 0.0, 0.0, 0.0, 0.0
    )
    depth = t_table.copy()
    labels = np.zeros((height, width), np.int32)
    table = np.broadcast_to(np.asarray(table_rgb, dtype=float), (height, width, 3))
    color = table.copy()
    for index, placement in enumerate(placements):
        fp = footprint(placement.shape) if isinstance(placement.shape, str) else placement.shape
        top_m = fp.height_m if placement.height_m is None else placement.height_m
        hit, t_top = _footprint_hits(
            _footprint_grid(fp), rays_W, X_WC[:3, 3], top_m,
            placement.x_m, placement.y_m, placement.yaw_rad,
        )
        seen = hit & (t_top < depth)  # nearer than what was drawn so far
        depth = np.where(seen, t_top, depth)
        labels[seen] = index + 1
        color[seen] = np.asarray(placement.color_rgb or fp.color_rgb, dtype=float)

    noisy_color, noisy_depth = _with_noise(rng, color_noise, depth_noise)
    return SyntheticMultiScene(
        color=noisy_color(color),
        depth=noisy_depth(depth),
        background_color=noisy_color(table),
        background_depth=noisy_depth(t_table),
        true_labels=labels,
        intrinsics=intrinsics,
        X_WC=X_WC,
        placements=tuple(placements),
    )
