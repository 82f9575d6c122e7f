"""Writes the bundled RGB-D example used by ``fgm-drake demo``.

A tape roll seen by a Kinect-like camera 0.85 m away, tilted 12 degrees,
with a cast shadow, Kinect depth noise and 16-bit millimetre depth files,
the way a real RGB-D camera writes them. Run from the repository root:
``python tools/make_example.py``; the output is deterministic.
"""

import json
from pathlib import Path

import numpy as np

from fgm_drake.io import write_color, write_depth
from fgm_drake.synthetic import render

OUT = Path(__file__).resolve().parents[1] / "fgm_drake" / "data" / "examples" / "tape"


def main() -> None:
    scene = render(
        "ring",
        x_m=0.03,
        y_m=-0.02,
        yaw_rad=0.3,
        distance_m=0.85,
        tilt_rad=np.radians(12),
        table_rgb=(170, 160, 140),
        shadow_offset_m=(0.02, 0.025),
        shadow_darkening=0.7,
        depth_noise=True,
        seed=7,
    )
    OUT.mkdir(parents=True, exist_ok=True)
    write_color(OUT / "color.png", scene.color)
    write_color(OUT / "background_color.png", scene.background_color)
    write_depth(OUT / "depth.png", scene.depth)
    write_depth(OUT / "background_depth.png", scene.background_depth)
    truth = np.repeat(scene.true_mask[..., None], 3, axis=2).astype(np.uint8) * 255
    write_color(OUT / "true_mask.png", truth)
    k = scene.intrinsics
    camera = {"fx": k.fx, "fy": k.fy, "cx": k.cx, "cy": k.cy, "width": k.width,
              "height": k.height, "depth_scale": 0.001, "X_WC": scene.X_WC.tolist()}
    (OUT / "camera.json").write_text(json.dumps(camera, indent=2) + "\n")
    print(f"wrote {OUT}")


if __name__ == "__main__":
    main()
