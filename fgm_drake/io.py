"""Reading and writing RGB-D images with OpenCV.

Colour files are 8-bit images (PNG, JPEG, ...), returned as RGB. Depth files
are 16-bit PNG in depth-scale units (millimetres by default, as RGB-D cameras
write them; 0 means no reading) or ``.npy`` float metres.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from fgm_drake.camera import valid_depth

# The median reading of a depth image from any RGB-D camera lies in here [m].
DEPTH_RANGE_M = (0.05, 20.0)


def read_color(path: str | Path) -> np.ndarray:
    """An 8-bit colour image as (H, W, 3) uint8 RGB."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"colour image {path} does not exist")
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise ValueError(f"cannot read {path} as an image; give a PNG or JPEG colour image")
    if image.dtype != np.uint8:
        raise ValueError(f"colour image {path} has dtype {image.dtype}; expected 8-bit colour")
    if image.ndim == 2:
        return cv2.cvtColor(image, cv2.COLOR_GRAY2RGB)
    if image.shape[2] == 4:
        return cv2.cvtColor(image, cv2.COLOR_BGRA2RGB)
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def read_depth(path: str | Path, depth_scale: float = 0.001) -> np.ndarray:
    """A depth image as (H, W) float32 metres; 0 where the sensor had no reading.

    Parameters
    ----------
    path : a 16-bit PNG (or other integer image) whose values times
        ``depth_scale`` are metres, or a ``.npy`` array of float metres.
    depth_scale : metres per integer unit (0.001 for millimetres).

    Raises ValueError for a missing or unreadable file, the wrong kind of
    array, or a median reading outside ``DEPTH_RANGE_M`` (a wrong unit).
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"depth image {path} does not exist")
    if not (depth_scale > 0 and np.isfinite(depth_scale)):
        raise ValueError(f"depth scale must be a positive number of metres, got {depth_scale}")
    if path.suffix.lower() == ".npy":
        try:
            depth = np.load(path, allow_pickle=False)
        except (ValueError, OSError) as error:
            raise ValueError(f"cannot read {path} as a numpy array: {error}") from None
        if depth.ndim != 2 or not np.issubdtype(depth.dtype, np.floating):
            raise ValueError(
                f"{path} must hold a 2-D float array of metres, got {depth.dtype} {depth.shape}"
            )
        return _plausible(depth.astype(np.float32), path,
                          "a .npy depth holds metres (divide millimetres by 1000)")
    image = cv2.imread(str(path), cv2.IMREAD_ANYDEPTH)
    if image is None:
        raise ValueError(f"cannot read {path} as an image; give a 16-bit PNG or a .npy file")
    if image.ndim != 2 or not np.issubdtype(image.dtype, np.integer):
        raise ValueError(
            f"depth image {path} must be single-channel integer (16-bit PNG), got "
            f"{image.dtype} with shape {image.shape}"
        )
    if image.dtype == np.uint8:
        raise ValueError(
            f"depth image {path} is 8-bit; depth needs 16-bit PNG (millimetres) or .npy metres"
        )
    return _plausible(image.astype(np.float32) * np.float32(depth_scale), path,
                      f"its values times the depth scale, {depth_scale:g} m per unit, "
                      "should be metres (0.001 for millimetres, the default)")


def _plausible(depth_m: np.ndarray, path: Path, units: str) -> np.ndarray:
    """``depth_m`` (H, W) [m], unless the median of its valid readings is
    out of any RGB-D camera's range: a depth in the wrong unit, which would
    otherwise plan on an object a thousand times too large or small."""
    readings = depth_m[valid_depth(depth_m)]
    if readings.size:
        median_m = float(np.median(readings))
        if not DEPTH_RANGE_M[0] <= median_m <= DEPTH_RANGE_M[1]:
            raise ValueError(
                f"depth image {path} reads a median {median_m:g} m, outside an RGB-D "
                f"camera's {DEPTH_RANGE_M[0]:g}-{DEPTH_RANGE_M[1]:g} m: {units}"
            )
    return depth_m


def write_color(path: str | Path, image: np.ndarray) -> None:
    """Writes (H, W, 3) uint8 RGB."""
    if not cv2.imwrite(str(path), cv2.cvtColor(image, cv2.COLOR_RGB2BGR)):
        raise ValueError(f"cannot write an image to {path}; check the folder and the extension")


def write_depth(path: str | Path, depth_m: np.ndarray, depth_scale: float = 0.001) -> None:
    """Writes (H, W) metres as 16-bit PNG in ``depth_scale`` units (invalid = 0),
    or as float32 ``.npy``."""
    path = Path(path)
    if path.suffix.lower() == ".npy":
        np.save(path, np.asarray(depth_m, dtype=np.float32))
        return
    valid = valid_depth(depth_m)
    units = np.where(valid, np.rint(np.where(valid, depth_m, 0) / depth_scale), 0)
    if units.max(initial=0) > np.iinfo(np.uint16).max:
        raise ValueError(
            f"depth up to {float(np.nanmax(depth_m)):.2f} m does not fit 16 bits at "
            f"{depth_scale} m per unit; use a larger depth scale or .npy"
        )
    if not cv2.imwrite(str(path), units.astype(np.uint16)):
        raise ValueError(f"cannot write a depth image to {path}")
