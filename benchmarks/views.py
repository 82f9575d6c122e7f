"""A trial's views, stage by stage, before and after: noise, copies, segmentation, background.

Every trial renders two views (the background, then the object), each a
colour and a depth image with the simulated Kinect's noise. On each
object's first trial set-up (``setup_trial(..., renderers=False)``, the
station's perception context) this script times, alternating the paths
round by round on the same images:

- the depth noise (``KinectDepthNoise``'s output, re-made with a new seed
  each round): its numpy code (``FGM_DRAKE_KERNELS=numpy``, the way before)
  and its compiled pass (``_compiled.kinect_noise``), and whether both give
  the same image to the last bit;
- the colour image's copy out of Drake's RGBA image: numpy's copy of the
  strided channels (before) and OpenCV's ``cvtColor`` (``color_array``);
- the segmentation of the trial's view against its background
  (``fgm_drake.segment``): its numpy code (before) and its compiled RGB-D
  pass (``_compiled.rgbd_foreground``; OpenCV's clean-up after it either
  way), and whether both give the same mask;
- the background view (``capture_background``, a new noise seed each
  round): rendered every time (``reuse=False``, before) and the station's
  kept clean images with the round's depth noise (after), and whether both
  give the same colour and depth images.

Medians in milliseconds. Usage::

    python benchmarks/views.py [--objects tape glue mouse] [--rounds 30]

Writes ``results/views.md``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from functools import partial
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _report import header, load_average, markdown_table, save, single_threaded  # noqa: E402

single_threaded()

from fgm_drake import kernels, segment  # noqa: E402
from fgm_drake.systems.perception import color_array  # noqa: E402
from fgm_drake.systems.scenario import load_scenario  # noqa: E402
from fgm_drake.systems.station import MakeGraspStation  # noqa: E402
from fgm_drake.systems.trials import TrialSpec, setup_trial  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _ms(function, *arguments) -> tuple[float, object]:
    start = time.perf_counter()
    result = function(*arguments)
    return (time.perf_counter() - start) * 1e3, result


def _noisy_depth(port, context) -> np.ndarray:
    return np.array(port.Eval(context).data)


def _numpy_copy(rgba) -> np.ndarray:
    """``color_array`` as it was: numpy's copy of the strided channels."""
    return np.array(rgba.data[..., :3], dtype=np.uint8)


def _on_kernels(make):
    """``make(round, *arguments)`` run on the kernel path named by its second argument."""
    def made(round_, path, *arguments):
        with kernels.kernels(path):
            return make(round_, *arguments)
    return made


def _reseeded_depth(round_, station, perception, port) -> np.ndarray:
    # A new seed: the noise is made again, the render is not.
    station.set_noise_seed(perception, 1000 + round_)
    return _noisy_depth(port, perception)


def _segmented(_round, images, config) -> np.ndarray:
    return segment(*images, config)


def _copied(_round, path, rgba) -> np.ndarray:
    return _numpy_copy(rgba) if path == "numpy" else color_array(rgba)


def _background(round_, path, station, context) -> np.ndarray:
    view = station.capture_background(context, 2000 + round_, label=False,
                                      reuse=path == "kept")
    return np.concatenate([view.color.ravel().astype(np.float32), view.depth.ravel()])


def _alternating(rounds: int, paths: tuple[str, str], make, *arguments,
                 prepare=None) -> tuple[dict[str, list[float]], bool]:
    """Times ``make(round, path, *arguments)`` on the two ``paths`` in turn,
    the first path alternating round by round (``prepare()``, untimed, before
    each call); returns the times [ms] per path and whether both made the
    same array every round."""
    times: dict[str, list[float]] = {path: [] for path in paths}
    same = True
    for round_ in range(rounds):
        made = {}
        for path in paths if round_ % 2 == 0 else paths[::-1]:
            if prepare is not None:
                prepare()
            ms, made[path] = _ms(make, round_, path, *arguments)
            times[path].append(ms)
        same &= bool(np.array_equal(made[paths[0]], made[paths[1]], equal_nan=True))
    return times, same


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--name", default="table2")
    parser.add_argument("--objects", nargs="+", default=["tape", "glue", "mouse"])
    parser.add_argument("--rounds", type=int, default=30)
    args = parser.parse_args()
    scenario = load_scenario(ROOT / "scenarios" / "paper.yaml", args.name)
    labels = scenario.object_labels()
    load_start = load_average()
    rows = []
    for name in args.objects:
        index = labels.index(name)
        station = MakeGraspStation(scenario, scenario.objects[index])
        setup = setup_trial(station, TrialSpec(name, index, 0), renderers=False)
        perception = station.perception_context(setup.context)
        depth_port, color_port = station.port("depth_image"), station.port("color_image")
        kernel_paths = ("numpy", "numba")
        noise, same_noise = _alternating(args.rounds, kernel_paths,
                                         _on_kernels(_reseeded_depth), station, perception,
                                         depth_port)
        copies, same_copy = _alternating(args.rounds, ("numpy", "opencv"), _copied,
                                         color_port.Eval(perception))
        images = (setup.view.color, setup.view.depth, setup.background.color,
                  setup.background.depth)
        masks, same_mask = _alternating(args.rounds, kernel_paths, _on_kernels(_segmented),
                                        images, scenario.planner)
        # The object view first, as in a trial: the perception context then
        # holds the object where it rests, not parked.
        backgrounds, same_background = _alternating(
            args.rounds, ("rendered", "kept"), _background, station, setup.context,
            prepare=partial(station.capture, setup.context, label=False))
        for stage, times, same in (
                ("depth noise", noise, same_noise),
                ("colour copy", copies, same_copy),
                ("segmentation", masks, same_mask),
                ("background view", backgrounds, same_background)):
            before_key, after_key = times  # the paths, before first
            b, a = statistics.median(times[before_key]), statistics.median(times[after_key])
            rows.append([name, stage, f"{before_key} {b:.2f}", f"{after_key} {a:.2f}",
                         f"{b / a:.1f}x", "yes" if same else "NO"])
            print(" | ".join(rows[-1]), flush=True)
    text = (
        header("A trial's views: depth noise, colour copy, segmentation and the background "
               "view, before and after")
        + f"- load average at the start {load_start}, at the end {load_average()}; "
        f"{args.rounds} rounds per object, the paths alternating; a 640 x 480 view each "
        "(the trial's own, in the station's perception context).\n"
        "- Each trial makes 2 depth images and copies 2 colour images (the background "
        "and the object view) plus 2 more copies when its segmenter reads them.\n\n"
        + markdown_table(["object", "stage", "before ms", "after ms", "ratio",
                          "same numbers"], rows))
    print(text)
    print(f"saved {save('views.md', text)}")


if __name__ == "__main__":
    main()
