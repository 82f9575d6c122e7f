"""numpy images as the Drake images the perception systems take."""

from pydrake.systems.sensors import ImageDepth32F, ImageRgba8U


def rgba_image(color):
    """(H, W, 3) uint8 RGB -> ImageRgba8U (opaque)."""
    image = ImageRgba8U(color.shape[1], color.shape[0])
    image.mutable_data[..., :3] = color
    image.mutable_data[..., 3] = 255
    return image


def depth_image(depth):
    """(H, W) float depth [m] -> ImageDepth32F."""
    image = ImageDepth32F(depth.shape[1], depth.shape[0])
    image.mutable_data[..., 0] = depth
    return image
