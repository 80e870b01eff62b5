"""Atomic file output: write to a temporary file in the target folder, then ``os.replace``.

A reader (or a resumed run after SIGKILL) sees either the old file or the complete new one, never a
partial write.
"""
from __future__ import annotations

import contextlib
import json
import os
import tempfile
from pathlib import Path
from typing import IO, Any, Iterator

import numpy as np


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it replaces ``path``, on error it is removed."""
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    os.close(fd)
    try:
        yield Path(tmp)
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
    with atomic_open(path, "w", encoding="utf-8") as f:
        json.dump(data, f, indent=indent, sort_keys=False, default=_json_default)
        f.write("\n")


def read_json(path: str | os.PathLike) -> Any:
    with open(path, "r", encoding="utf-8") as f:
        return json.load(f)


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
