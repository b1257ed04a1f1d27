"""The folder of a sweep or a league: one sweep at a time, and only the sweep it was made for.

Decisions:

- Lock: ``OUT/.lock``, an exclusive ``fcntl.flock`` taken without waiting and held for the whole
  sweep (runs and files). The kernel releases a flock when its process ends, however it ends
  (SIGKILL, a crash), so the lock of a dead sweep is simply taken: nothing stale is left to
  clean up or to guess about. The file holds the holder's pid, host and start time, for the
  message of a second sweep, which stops (``SweepError``) rather than wait. The file is never
  removed: a sweep that removed it could leave two sweeps each holding a lock on a different
  file of that name. flock is POSIX (Linux, macOS; on Windows the folder is not locked); on
  Linux NFS emulates it with byte-range locks, which work across machines where the server
  supports locking.
- Definition: what decides which runs a folder holds, as JSON: the scenario as named and the
  base scenario it resolved to, then every spec field that changes the runs (sweep: grid,
  seeds, overrides, jitter, record; league: controllers, scenarios, seeds, overrides, record),
  and the content hash of each file of one's own pieces the runs run (a controller's or a
  person's module, a walker's MJCF: ``own_files``), so that a sweep resumed after one was
  edited does not mix its two versions. Not: workers, scheduler, progress. It is stored as ``definition`` in the folder's manifest
  (``sweep.json``, ``league.json``) as soon as the folder is taken, before any run, so that a
  sweep killed at any time leaves it behind.
- A used folder (anything in it but the lock): with the same definition, the sweep resumes
  (the runs done are skipped); with another one, or a manifest without a definition (written by
  an earlier version), it is refused with the fields that differ, unless ``overwrite``: then
  everything in it but the lock is removed first. A used folder without the manifest is not a
  sweep's: refused even with ``overwrite`` (a folder no sweep made is never emptied).
"""

from __future__ import annotations

import contextlib
import datetime
import json
import os
import shutil
import socket
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from friwalk_mj.files import jsonable, read_json, write_json
from friwalk_mj.sweep.spec import SweepError

LOCK_NAME = ".lock"


def _holder(fd: int) -> str:
    try:
        data = json.loads(os.pread(fd, 4096, 0))
        return f"pid {data['pid']} on {data['host']}, started {data['started']}"
    except (OSError, ValueError, TypeError, KeyError):
        return "holder unknown"


@contextlib.contextmanager
def locked(out: Path, kind: str = "sweep") -> Iterator[None]:
    """Hold ``out/.lock`` (``out`` is made if missing); SweepError naming the holder when another
    process holds it. Without ``fcntl`` (Windows) the folder is not locked."""
    if out.exists() and not out.is_dir():
        raise SweepError(f"{out} is a file, not a folder; choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    try:
        import fcntl
    except ImportError:
        yield
        return
    fd = os.open(out / LOCK_NAME, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise SweepError(
                f"{out} is in use by another {kind} ({_holder(fd)}); wait for it to end or "
                "choose another --out"
            ) from None
        except OSError as error:
            raise SweepError(f"cannot lock {out / LOCK_NAME}: {error}") from None
        started = datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds")
        holder = {"pid": os.getpid(), "host": socket.gethostname(), "started": started}
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(holder) + "\n").encode(), 0)
        yield
    finally:
        os.close(fd)  # releases the lock


def _normal(definition: dict[str, Any]) -> Any:
    """``definition`` as it reads back from JSON (tuples become lists, NaN null)."""
    return json.loads(json.dumps(jsonable(definition), allow_nan=False))


def _clear(out: Path) -> None:
    for entry in out.iterdir():
        if entry.name == LOCK_NAME:
            continue
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry)
        else:
            entry.unlink()


@contextlib.contextmanager
def claim(
    out: Path, manifest: str, definition: dict[str, Any], overwrite: bool = False
) -> Iterator[None]:
    """Take ``out`` for the sweep of ``definition`` (module docstring) for the ``with`` block.

    Args:
        out: the sweep's folder.
        manifest: the file that stores the definition, ``sweep.json`` or ``league.json``.
        definition: what decides the runs (JSON-able).
        overwrite: empty a folder that holds another sweep (or the same) instead of refusing.

    Raises:
        SweepError: the folder is locked by another process, holds another sweep (and not
            ``overwrite``), or holds files but no manifest.
    """
    kind = Path(manifest).stem
    wanted = _normal(definition)
    with locked(out, kind):
        path = out / manifest
        used = any(entry.name != LOCK_NAME for entry in out.iterdir())
        if used and not path.exists():
            raise SweepError(
                f"{out} holds files but no {manifest}: not a {kind} folder, and it is left as "
                "it is; choose another --out"
            )
        if used:
            data = read_json(path)
            stored = data.get("definition") if isinstance(data, dict) else None
            if not overwrite and stored != wanted:
                raise SweepError(
                    f"{out} holds another {kind}: {_difference(stored, wanted)}; "
                    f"--overwrite replaces it, or choose another --out"
                )
            if overwrite:
                _clear(out)
        if not path.exists():
            write_json(path, {"definition": wanted})
        yield


def _difference(stored: Any, wanted: dict[str, Any]) -> str:
    if not isinstance(stored, dict):
        return "its definition is not stored (written by an earlier version)"
    new = [key for key in wanted if key not in stored]
    if new:
        return f"it was written by an earlier version (its definition has no {', '.join(new)})"
    keys = [key for key in wanted if stored.get(key) != wanted[key]]
    keys += [key for key in stored if key not in wanted]
    named = [_entries(key, stored.get(key), wanted.get(key)) for key in keys]
    return f"its {', '.join(named)} differ{'s' if len(keys) == 1 else ''}"


def _entries(key: str, stored: Any, wanted: Any) -> str:
    """``key``, with the entries that differ when both are mappings (``own_files (ctrl.py)``:
    the file whose content changed)."""
    if not (isinstance(stored, dict) and isinstance(wanted, dict)):
        return key
    entries = sorted(k for k in stored.keys() | wanted.keys() if stored.get(k) != wanted.get(k))
    return f"{key} ({', '.join(entries)})"
