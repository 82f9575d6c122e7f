"""The one place where images given to the public API are checked.

Each check raises ValueError saying what was expected, what came, and what to
do, so that bad input never fails deep inside numpy or OpenCV.
"""

from __future__ import annotations

import numpy as np

from fgm_drake.camera import valid_depth


def _describe(array: object) -> str:
    if isinstance(array, np.ndarray):
        return f"an array of shape {array.shape} and dtype {array.dtype}"
    return f"a {type(array).__name__}"


def as_color(image: object, what: str) -> np.ndarray:
    """A uint8 (H, W, 3) RGB image, converted to float in [0, 1]."""
    if not isinstance(image, np.ndarray) or image.ndim != 3 or image.shape[2] != 3:
        raise ValueError(
            f"{what} must be a uint8 RGB image of shape (H, W, 3), got {_describe(image)}; "
            "drop an alpha channel with image[..., :3]"
        )
    if image.dtype != np.uint8:
        raise ValueError(
            f"{what} must have dtype uint8 (0-255), got {image.dtype}; "
            "convert with (image * 255).astype(np.uint8) if it is float in [0, 1]"
        )
    return image.astype(np.float32) * np.float32(1.0 / 255.0)


def as_depth(image: object, what: str) -> np.ndarray:
    """A float (H, W) depth image in metres."""
    if isinstance(image, np.ndarray) and image.ndim == 3 and image.shape[2] == 1:
        image = image[..., 0]
    if not isinstance(image, np.ndarray) or image.ndim != 2:
        raise ValueError(
            f"{what} must be a depth image of shape (H, W) in metres, got {_describe(image)}"
        )
    if not np.issubdtype(image.dtype, np.floating):
        raise ValueError(
            f"{what} must be float metres, got dtype {image.dtype}; a 16-bit depth image in "
            "millimetres converts with depth.astype(np.float32) * 0.001"
        )
    return image


def as_mask(mask: object, what: str = "mask") -> np.ndarray:
    """A bool (H, W) mask."""
    if not isinstance(mask, np.ndarray) or mask.ndim != 2:
        raise ValueError(f"{what} must be a bool array of shape (H, W), got {_describe(mask)}")
    if mask.dtype != bool:
        if np.issubdtype(mask.dtype, np.integer) and np.isin(mask, (0, 1)).all():
            return mask.astype(bool)
        raise ValueError(
            f"{what} must be bool (or 0/1 integers), got dtype {mask.dtype}; "
            "threshold it first, e.g. mask > 0"
        )
    return mask


def require_same_shape(named: dict[str, np.ndarray]) -> tuple[int, int]:
    """All images share one (H, W); returns it."""
    shapes = {name: image.shape[:2] for name, image in named.items()}
    first = next(iter(shapes.values()))
    if any(shape != first for shape in shapes.values()):
        listing = ", ".join(f"{name} {s[1]}x{s[0]}" for name, s in shapes.items())
        raise ValueError(
            f"images must all have the same size (W x H px), got {listing}; "
            "register and crop them to one size"
        )
    return first


def require_some_valid_depth(depth: np.ndarray, what: str) -> np.ndarray:
    """The valid-depth mask, or ValueError when no pixel has usable depth."""
    valid = valid_depth(depth)
    if not valid.any():
        raise ValueError(
            f"{what} has no valid pixel (every value is 0, NaN or inf); check that it is in "
            "metres (pass --depth-scale for integer files) and that the sensor saw the scene"
        )
    return valid
