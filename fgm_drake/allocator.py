"""The memory allocator the simulation commands run with.

A grasp trial's time steps allocate and free many small blocks inside Drake,
and glibc's malloc is slow at that: with gperftools' tcmalloc preloaded, a
trial took 2.91 s against 3.45 s (1.19x, ``benchmarks/allocator.py``) and
110 ``table2`` trials on 2 workers 172.9 against 193.0 s (1.12x;
2026-12-17), with every record the same to the last bit (the allocator
changes no arithmetic). So ``fgm-drake trials`` and ``fgm-drake show``
start themselves again with the allocator preloaded (``LD_PRELOAD``; Linux
only) when one is installed, e.g. ``apt install libtcmalloc-minimal4``.

``FGM_DRAKE_MALLOC`` chooses:

- ``auto`` (the default): tcmalloc, else jemalloc, when installed; else the
  C library's;
- ``system``: the C library's malloc (no restart);
- ``tcmalloc`` or ``jemalloc``: that one, or an error when it is missing;
- a path to a shared library to preload.

Workers the batch starts inherit it. Dask workers elsewhere, and programs
that import fgm_drake, get it from ``LD_PRELOAD`` set when they start
(:func:`find_allocator` names the file).
"""

from __future__ import annotations

import ctypes.util
import logging
import os
import sys
from pathlib import Path

logger = logging.getLogger(__name__)

ENVIRONMENT_VARIABLE = "FGM_DRAKE_MALLOC"
# Set in the restarted process: the library it was started with.
RESTARTED_WITH = "FGM_DRAKE_MALLOC_PRELOADED"
# By preference: name, the library's name for ctypes.util.find_library, its
# file names, and the package that installs it (Debian and Ubuntu).
_KNOWN = (
    ("tcmalloc", "tcmalloc_minimal", ("libtcmalloc_minimal.so.4", "libtcmalloc_minimal.so"),
     "libtcmalloc-minimal4"),
    ("jemalloc", "jemalloc", ("libjemalloc.so.2", "libjemalloc.so"), "libjemalloc2"),
)
_SEARCH_DIRS = ("/usr/lib/x86_64-linux-gnu", "/usr/lib/aarch64-linux-gnu", "/usr/lib64",
                "/usr/lib", "/usr/local/lib", "/lib/x86_64-linux-gnu", "/lib64")
CHOICES = ("auto", "system", *(name for name, *_ in _KNOWN))


def _choice(environ: dict[str, str]) -> str:
    return environ.get(ENVIRONMENT_VARIABLE, "").strip() or "auto"


def _installed(name: str) -> Path | None:
    """The file of a known allocator (``tcmalloc``, ``jemalloc``), or None."""
    _, library, files, _ = next(entry for entry in _KNOWN if entry[0] == name)
    for folder in (Path(sys.prefix) / "lib", *map(Path, _SEARCH_DIRS)):
        for file in files:
            if (folder / file).is_file():
                return folder / file
    found = ctypes.util.find_library(library)
    return Path(found) if found else None


def find_allocator(environ: dict[str, str] | None = None) -> Path | None:
    """The library ``FGM_DRAKE_MALLOC`` asks for (module docstring), or None
    for the C library's malloc.

    Raises ValueError for a value that is neither a known name nor an
    existing file, or a named allocator that is not installed."""
    environ = os.environ if environ is None else environ
    choice = _choice(environ)
    if choice == "system":
        return None
    if choice == "auto":
        for name, *_ in _KNOWN:
            found = _installed(name)
            if found is not None:
                return found
        return None
    for name, _, _, package in _KNOWN:
        if choice == name:
            found = _installed(name)
            if found is None:
                raise ValueError(
                    f"{ENVIRONMENT_VARIABLE}={choice}, but {name} is not installed (on Debian "
                    f"or Ubuntu: apt install {package}); or set {ENVIRONMENT_VARIABLE}=auto "
                    "or system")
            return found
    path = Path(choice).expanduser()
    if not path.is_file():
        raise ValueError(
            f"{ENVIRONMENT_VARIABLE}={choice!r} is not one of {', '.join(CHOICES)} nor a file; "
            "give a shared library to preload (e.g. /usr/lib/x86_64-linux-gnu/"
            "libtcmalloc_minimal.so.4) or one of those names")
    return path


def active_allocator() -> str:
    """Which malloc this process runs with: a known allocator's name and the
    file mapped into the process (read from ``/proc/self/maps``), or
    ``"system"``."""
    try:
        maps = Path("/proc/self/maps").read_text()
    except OSError:
        return "system"
    for name, library, _, _ in _KNOWN:
        for line in maps.splitlines():
            path = line.rsplit(" ", 1)[-1]
            if Path(path).name.startswith(f"lib{library}.so"):
                return f"{name} ({path})"
    preloaded = os.environ.get(RESTARTED_WITH)
    if preloaded and (preloaded in maps or str(Path(preloaded).resolve()) in maps):
        return f"preloaded ({preloaded})"
    return "system"


def child_environment(choice: str, environ: dict[str, str] | None = None) -> dict[str, str]:
    """``environ`` (this process's by default) for a child command that
    should choose its allocator afresh by ``FGM_DRAKE_MALLOC=choice``:
    without ``LD_PRELOAD`` or the mark of a restart, so that nothing this
    process preloads carries over."""
    environ = os.environ if environ is None else environ
    child = {k: v for k, v in environ.items() if k not in ("LD_PRELOAD", RESTARTED_WITH)}
    child[ENVIRONMENT_VARIABLE] = choice
    return child


def restart_with_allocator(environ: dict[str, str] | None = None) -> None:
    """Replaces this process with the same command run with the allocator
    :func:`find_allocator` gives preloaded (``os.execve``; it returns only
    when there is nothing to do: no allocator wanted or installed, not
    Linux, already loaded, or this is the restarted process).

    With ``auto``, a process started with ``LD_PRELOAD`` set is left as it
    is (the user preloads what they chose). Call it first thing, before
    threads or files are opened: the command starts over from its
    ``sys.orig_argv``. Raises ValueError as :func:`find_allocator` does."""
    environ = dict(os.environ if environ is None else environ)
    library = find_allocator(environ)
    if library is None or not sys.platform.startswith("linux"):
        return
    if not sys.executable or len(sys.orig_argv) < 2:
        return  # an embedded interpreter: no command line to start again
    if environ.get(RESTARTED_WITH):
        if active_allocator() == "system":
            logger.warning("%s could not be preloaded; running with the system's malloc",
                           environ[RESTARTED_WITH])
        return
    preload = environ.get("LD_PRELOAD", "").strip()
    if active_allocator() != "system" or (preload and _choice(environ) == "auto"):
        return  # loaded already, or the user preloads what they chose
    environ["LD_PRELOAD"] = f"{library} {preload}".strip()
    environ[RESTARTED_WITH] = str(library)
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        os.execve(sys.executable, [sys.executable, *sys.orig_argv[1:]], environ)
    except OSError as error:
        logger.warning("could not start again with %s preloaded (%s); running with the "
                       "system's malloc", library, error)


def missing_hint() -> str | None:
    """What to install for faster trials, when ``auto`` found no allocator
    (None otherwise). ``fgm-drake -v trials`` prints it after a run that
    succeeded: never before an error, and not without ``-v``."""
    if _choice(dict(os.environ)) != "auto" or not sys.platform.startswith("linux"):
        return None
    if find_allocator() is not None or active_allocator() != "system":
        return None
    return (f"note: trials run about 1.1-1.2x faster with tcmalloc (on Debian or Ubuntu: apt "
            f"install {_KNOWN[0][3]}); {ENVIRONMENT_VARIABLE}=system hides this note")
