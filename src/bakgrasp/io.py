"""Atomic file output: write to a temporary file in the target folder, then ``os.replace``.

A reader (or a resumed run after SIGKILL) sees either the old file or the complete new one, never a
partial write.  Files get the permissions the process's umask gives a new file (``mkstemp`` would leave
them 0600).  JSON is strict: NaN or infinity is refused where it is written (``allow_nan=False``), and the
readers name the file they could not read.
"""

from __future__ import annotations

import contextlib
import csv
import ctypes
import hashlib
import json
import os
import sys
import tempfile
from pathlib import Path
from typing import IO, Any, Iterator

import numpy as np

from .errors import BadData, MissingInput


def _umask() -> int:
    try:  # Linux: read it without changing it (os.umask would, for a moment, for every thread)
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except OSError:
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike, suffix: str = ".tmp") -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it replaces ``path``, on error it is removed."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=suffix, dir=target.parent)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        raise


@contextlib.contextmanager
def atomic_open(path: str | os.PathLike, mode: str = "w", **kw: Any) -> Iterator[IO]:
    with atomic_path(path) as tmp, open(tmp, mode, **kw) as f:
        yield f
        f.flush()
        os.fsync(f.fileno())


def write_json(path: str | os.PathLike, data: Any, indent: int = 2) -> None:
    """Strict JSON, atomically: a NaN or infinity anywhere in ``data`` raises naming the file (write
    ``None`` for an undefined value instead)."""
    try:
        text = json.dumps(data, indent=indent, sort_keys=False, default=_json_default, allow_nan=False)
    except ValueError as exc:
        raise ValueError(
            f"{path}: refusing to write a non-finite number ({exc}); first at {_first_nonfinite(data) or '?'}"
        ) from None
    with atomic_open(path, "w", encoding="utf-8") as f:
        f.write(text + "\n")


def _first_nonfinite(d: Any, where: str = "") -> str | None:
    if isinstance(d, float) and not np.isfinite(d):
        return where or "(top level)"
    if isinstance(d, dict):
        items = d.items()
    elif isinstance(d, (list, tuple)):
        items = enumerate(d)
    else:
        return None
    for k, v in items:
        hit = _first_nonfinite(v, f"{where}.{k}" if where else str(k))
        if hit:
            return hit
    return None


def read_json(path: str | os.PathLike) -> Any:
    """Parse a JSON file; a missing, truncated or foreign file raises naming it."""
    p = Path(path)
    if not p.is_file():
        raise MissingInput(f"{p} is missing")
    try:
        return json.loads(p.read_text(encoding="utf-8"), parse_constant=_no_constant)
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise BadData(f"{p}: not valid JSON ({exc})") from None


def _no_constant(name: str) -> Any:
    raise json.JSONDecodeError(f"non-finite number {name}", name, 0)


def load_npy(path: str | os.PathLike, mmap: bool = True) -> np.ndarray:
    """``np.load`` of one array (memory-mapped by default); a missing, truncated or foreign file raises an
    error naming it instead of numpy's ``mmap length is greater than file size``."""
    p = Path(path)
    if not p.is_file():
        raise MissingInput(f"{p} is missing")
    try:
        arr = np.load(p, mmap_mode="r" if mmap else None, allow_pickle=False)
    except (ValueError, OSError, EOFError) as exc:
        raise BadData(f"{p}: unreadable array file — truncated or not a .npy file ({exc})") from None
    if not isinstance(arr, np.ndarray):
        raise BadData(f"{p}: expected one array, found an archive")
    return arr


def require_finite(name: str, arr: np.ndarray, lo: float | None = None, hi: float | None = None) -> None:
    """Refuse NaN/inf (and values outside [lo, hi]) in ``arr``; the message names ``name`` and the count."""
    a = np.asarray(arr)
    if not np.issubdtype(a.dtype, np.floating):
        return
    bad = ~np.isfinite(a)
    if bad.any():
        raise BadData(f"{name}: {int(bad.sum()):,} of {a.size:,} values are NaN or infinite")
    if lo is not None and (a < lo).any() or hi is not None and (a > hi).any():
        raise BadData(f"{name}: values outside [{lo}, {hi}] (min {float(a.min()):.4g}, max {float(a.max()):.4g})")


def write_npz(path: str | os.PathLike, **arrays: Any) -> None:
    """``np.savez_compressed`` atomically (object arrays are refused: files load with allow_pickle=False)."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.savez_compressed(f, **arrays)


def write_npy(path: str | os.PathLike, arr: np.ndarray) -> None:
    """``np.save`` atomically (loadable with ``mmap_mode="r"``)."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            np.save(f, np.asarray(arr))


def prune(folder: str | os.PathLike, keep: set[str], pattern: str = "*.npz") -> None:
    """Remove the outputs in ``folder`` no longer asked for (names not in ``keep``) and the temporary
    files a killed run left behind."""
    folder = Path(folder)
    for f in folder.glob(pattern):
        if f.name not in keep:
            f.unlink()
    for f in folder.glob(".*.tmp"):
        with contextlib.suppress(FileNotFoundError):
            f.unlink()


def _json_default(o: Any) -> Any:
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    raise TypeError(f"not JSON serialisable: {type(o).__name__}")


def file_sha(*paths: str | os.PathLike, digits: int = 16, names: bool = False) -> str:
    """The first ``digits`` hex digits of the SHA-256 of the files' bytes in order (each preceded by its
    file name when ``names``), read in 1 MiB blocks."""
    h = hashlib.sha256()
    for path in paths:
        if names:
            h.update(Path(path).name.encode())
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
    return h.hexdigest()[:digits]


def write_csv(path: str | os.PathLike, rows: list[dict[str, Any]]) -> None:
    """Rows of dicts (the first one's keys are the header) as CSV, atomically."""
    with atomic_open(path, "w", newline="", encoding="utf-8") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


@contextlib.contextmanager
def quiet_stdout(stderr: bool = False) -> Iterator[None]:
    """Silence the process's C-level stdout (file descriptor 1; with ``stderr`` also 2) inside the block:
    PyBullet prints its build time on import (to stderr) and V-HACD its progress (to stdout), which would
    corrupt a command's JSON output and bury a stage's summary.  The C library's buffers are flushed before
    the descriptors are restored, so nothing printed inside leaks out later."""
    fds = (1, 2) if stderr else (1,)
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(fd) for fd in fds]
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        for fd in fds:
            os.dup2(devnull, fd)
        yield
    finally:
        try:
            ctypes.CDLL(None).fflush(None)
        except (OSError, AttributeError):  # no C library to flush (not on Linux/macOS)
            pass
        for fd, old in zip(fds, saved):
            os.dup2(old, fd)
            os.close(old)
        os.close(devnull)


def import_pybullet() -> Any:
    """``pybullet``, imported without its build-time banner."""
    with quiet_stdout(stderr=True):
        # lazy: imported under quiet_stdout, which keeps its build banner off the console
        import pybullet

    return pybullet
