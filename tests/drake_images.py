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


def fix_segmenter_images(system, context, scene):
    """Fixes a system's colour, depth and background image inputs (an
    RgbdSegmenter's names) to a synthetic scene's images."""
    for port, image in (("color_image", rgba_image(scene.color)),
                        ("depth_image", depth_image(scene.depth)),
                        ("background_color_image", rgba_image(scene.background_color)),
                        ("background_depth_image", depth_image(scene.background_depth))):
        system.GetInputPort(port).FixValue(context, image)
