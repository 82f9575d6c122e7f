"""Shared header and output for benchmark scripts: machine, versions, date."""

from __future__ import annotations

import datetime
import os
import platform
import shutil
import sys
from pathlib import Path

import numpy as np

from fgm_drake.report import markdown_table  # noqa: F401 - re-exported for the scripts

RESULTS = Path(__file__).resolve().parent / "results"


def single_threaded() -> None:
    """Pins BLAS, OpenMP, numba and OpenCV to one thread; call before numpy
    does any work."""
    for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
                 "NUMBA_NUM_THREADS"):
        os.environ.setdefault(name, "1")
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except ImportError:
        pass
    # OpenCV's own pool (its blur and masks in the planner's set-up): on the
    # crops a plan blurs it made no difference in one run, 2026-12-17.
    import cv2

    cv2.setNumThreads(1)


def header(title: str) -> str:
    from importlib import metadata

    try:
        drake = metadata.version("drake")  # pydrake itself has no __version__
    except metadata.PackageNotFoundError:
        drake = "not installed"
    try:
        import numba

        numba_version = numba.__version__
    except ImportError:
        numba_version = "not installed"
    from fgm_drake import allocator, kernels

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (
        f"# {title}\n\n"
        f"- date: {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M UTC}\n"
        f"- machine: {cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}\n"
        f"- Python {platform.python_version()}, NumPy {np.__version__}, Drake {drake}, "
        f"numba {numba_version} (planner kernels: {kernels.active_kernels()})\n"
        f"- command: {' '.join([Path(sys.argv[0]).name, *sys.argv[1:]])}\n"
        f"- memory allocator of this process: {allocator.active_allocator()}\n"
    )


def load_average() -> str:
    """The 1, 5 and 15 min load averages as "a / b / c"."""
    return " / ".join(f"{x:.2f}" for x in os.getloadavg())


def save(name: str, text: str) -> Path:
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / name
    path.write_text(text)
    return path


def keep_batch_files(output: Path, target: Path, names: tuple[str, ...]) -> None:
    """Copies the files ``names`` of a batch's folder ``output`` (those it
    has) into ``target``, which is made anew."""
    if target.exists():
        shutil.rmtree(target)
    target.mkdir(parents=True)
    for name in names:
        if (output / name).exists():
            shutil.copy2(output / name, target / name)
