"""Where a batch keeps its trials: ``DIR/trials.jsonl`` and ``DIR/batch.lock``.

Every finished trial is appended to ``DIR/trials.jsonl`` at once (one JSON
object a line, flushed to disk), so a batch that is killed loses only the
trials in flight, and :func:`load_results` drops a last line cut short.
:func:`batch_lock` lets one batch at a time use a results folder. Free of
pydrake: results can be read where Drake is not installed.
"""

from __future__ import annotations

import json
import logging
import os
import socket
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

logger = logging.getLogger(__name__)

RESULTS_NAME = "trials.jsonl"
# Held in the results folder while a batch runs there.
LOCK_NAME = "batch.lock"
# A lock file younger than this with no owner written yet is being written [s].
_LOCK_WRITE_GRACE_S = 10.0


# The fields of a record (and of its picks and attempts) that time the run:
# two runs of the same trial may differ only in these.
CLOCK_FIELDS = ("planning_ms", "wall_time_s")


def without_clocks(record):
    """A record (a JSON value) with :data:`CLOCK_FIELDS` left out at every
    depth, so that two runs of one trial compare equal when only their
    clocks differ."""
    if isinstance(record, dict):
        return {k: without_clocks(v) for k, v in record.items() if k not in CLOCK_FIELDS}
    if isinstance(record, list):
        return [without_clocks(v) for v in record]
    return record


def load_results(path: Path) -> list[dict]:
    """The finished trials in a results file. A last line cut short by a
    kill is dropped (and rewritten away), so the file stays valid JSONL."""
    if not path.exists():
        return []
    records, good_lines, bad = [], [], 0
    for line in path.read_text().splitlines():
        if not line.strip():
            continue
        try:
            record = json.loads(line)
        except json.JSONDecodeError:
            bad += 1
            continue
        if isinstance(record, dict) and "id" in record and "outcome" in record:
            records.append(record)
            good_lines.append(line)
    if bad:
        logger.warning("%s: dropped %d unreadable line(s) from an interrupted run", path, bad)
        path.write_text("".join(f"{line}\n" for line in good_lines))
    return records


def append_result(path: Path, record: dict) -> None:
    """Adds one finished trial to a results file, on disk before it returns."""
    with path.open("a") as stream:
        stream.write(json.dumps(record) + "\n")
        stream.flush()
        os.fsync(stream.fileno())


# --- One batch per folder -----------------------------------------------------


class BatchInUse(ValueError):
    """Another batch is running on the same results folder."""


def _process_start_ticks(pid: int) -> str | None:
    """When a process started (clock ticks since boot, from /proc), or None.
    With the pid it tells a live batch from a new process that reused the
    pid of a killed one."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    return stat.rsplit(")", 1)[1].split()[19]


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # it exists, owned by someone else
        return True
    return True


def _lock_holder(path: Path) -> dict | None:
    """Who holds a lock file, or None when the lock is stale (its batch is
    gone). A lock from another host cannot be checked and counts as held."""
    try:
        holder = json.loads(path.read_text())
        pid = int(holder["pid"])
    except FileNotFoundError:
        return None
    except (OSError, ValueError, KeyError, TypeError):
        # Unreadable: just created and not yet written, or garbage.
        try:
            young = time.time() - path.stat().st_mtime < _LOCK_WRITE_GRACE_S
        except OSError:
            return None
        return {"pid": "?", "host": "?", "started": "just now"} if young else None
    if holder.get("host") != socket.gethostname():
        return holder
    if not _pid_alive(pid):
        return None
    start = holder.get("start_ticks")
    if start is not None and _process_start_ticks(pid) not in (None, start):
        return None  # the pid now belongs to another process
    return holder


def refuse_file_as_folder(folder: Path, what: str, hint: str = "") -> None:
    """Raises ValueError when ``folder``, or a folder above it, is a file,
    naming it as ``what``; creates nothing (the command line checks this
    before anything else)."""
    if folder.is_file() or any(parent.is_file() for parent in folder.parents):
        raise ValueError(f"{what} {folder} is a file, or under one: give a folder{hint}")


def require_batch_folder(folder: Path) -> None:
    """Makes ``folder`` (and its parents) for a batch's results, or raises
    ValueError saying why it cannot be one (a file there, no permission)."""
    refuse_file_as_folder(folder, "the batch's output", " (--output DIR)")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise ValueError(f"cannot make the batch's output folder {folder}: "
                         f"{error.strerror}") from None


@contextmanager
def batch_lock(folder: Path) -> Iterator[Path]:
    """Holds ``folder/batch.lock`` for the duration of a batch.

    Raises :class:`BatchInUse` at once when a live batch holds it; a lock
    left by a killed batch (its pid gone, or reused) is removed. The lock
    goes on any exit that runs Python's ``finally`` (an exception, Ctrl-C,
    SIGTERM through the command line's handler); SIGKILL leaves a stale
    lock, which the next batch detects.
    """
    require_batch_folder(folder)
    path = folder / LOCK_NAME
    owner = {"pid": os.getpid(), "host": socket.gethostname(),
             "start_ticks": _process_start_ticks(os.getpid()),
             "started": time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()),
             "command": " ".join(sys.argv)}
    for _ in range(3):  # a stale lock is removed, then taken; another batch may race us
        try:
            descriptor = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            holder = _lock_holder(path)
            if holder is not None:
                raise BatchInUse(
                    f"{folder} is in use by another batch (pid {holder.get('pid')} on "
                    f"{holder.get('host')}, started {holder.get('started')}); wait for it to "
                    f"finish or give another --output (if no batch runs, delete {path})"
                ) from None
            logger.warning("removing the stale lock %s of a batch that is gone", path)
            path.unlink(missing_ok=True)
            continue
        with os.fdopen(descriptor, "w") as stream:
            json.dump(owner, stream)
        break
    else:
        raise BatchInUse(f"cannot take the lock {path}: other batches keep taking it")
    try:
        yield path
    finally:
        try:
            if json.loads(path.read_text()).get("pid") == os.getpid():
                path.unlink()
        except (OSError, ValueError):
            pass
