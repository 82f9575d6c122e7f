"""Shared fixtures: synthetic scenes with known answers."""

import numpy as np
import pytest

from fgm_drake.synthetic import render


@pytest.fixture(scope="session")
def scene_cache():
    cache = {}

    def get(shape, **kwargs):
        key = (shape, tuple(sorted(kwargs.items())))
        if key not in cache:
            cache[key] = render(shape, **kwargs)
        return cache[key]

    return get


def filled_ellipse_mask(shape, center, a, b, angle_rad):
    """A bool mask of a filled ellipse: semi-axes a (along angle) and b [px]."""
    v, u = np.mgrid[: shape[0], : shape[1]].astype(float)
    du, dv = u - center[0], v - center[1]
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    x, y = c * du + s * dv, -s * du + c * dv
    return (x / a) ** 2 + (y / b) ** 2 <= 1.0
