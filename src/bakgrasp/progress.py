"""Progress that reads well in a terminal and in a log file.

:func:`progress` is tqdm's bar when stderr is a terminal; otherwise (``dvc repro > log``, CI) a
:class:`PlainProgress` that prints a plain line — ``train: 5/16 epoch (31 %), 55 s, train=0.49 val=0.51`` —
at most every ``interval`` seconds and once at the end, with no escape codes and no carriage returns, so
summary lines never run onto a bar.  ``TQDM_DISABLE=1`` silences both.  Same interface for what the stages
use: iteration, ``update``, ``set_postfix``, a context manager.
"""

from __future__ import annotations

import os
import sys
import time
from typing import Any, Iterable, Iterator

from tqdm.auto import tqdm

PLAIN_INTERVAL = 30.0  # seconds between plain lines


class PlainProgress:
    def __init__(
        self,
        iterable: Iterable | None = None,
        total: int | None = None,
        desc: str = "",
        unit: str = "it",
        initial: int = 0,
        interval: float = PLAIN_INTERVAL,
        stream=None,
    ):
        self.iterable, self.desc, self.unit, self.n = iterable, desc or "progress", unit, int(initial)
        self.total = total if total is not None else (len(iterable) if hasattr(iterable, "__len__") else None)
        self.interval, self.stream = interval, stream or sys.stderr
        self.start = self.last = time.monotonic()
        self.postfix = ""
        self.closed = False

    def __iter__(self) -> Iterator[Any]:
        for item in self.iterable or ():
            yield item
            self.update(1)
        self.close()

    def __enter__(self) -> "PlainProgress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def update(self, n: int = 1) -> None:
        self.n += n
        now = time.monotonic()
        if now - self.last >= self.interval:
            self.last = now
            self._line()

    def set_postfix(self, ordered_dict: dict | None = None, refresh: bool = True, **kw: Any) -> None:  # noqa: ARG002
        items = {**(ordered_dict or {}), **kw}
        self.postfix = " ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in items.items())

    def close(self) -> None:
        if not self.closed:
            self.closed = True
            self._line()

    def _line(self) -> None:
        done = f"{self.n}/{self.total}" if self.total else str(self.n)
        pct = f" ({100 * self.n / self.total:.0f} %)" if self.total else ""
        tail = f", {self.postfix}" if self.postfix else ""
        self.stream.write(f"{self.desc}: {done} {self.unit}{pct}, {time.monotonic() - self.start:.0f} s{tail}\n")
        self.stream.flush()


class _Silent(PlainProgress):
    def _line(self) -> None:
        pass


def progress(
    iterable: Iterable | None = None,
    *,
    total: int | None = None,
    desc: str = "",
    unit: str = "it",
    initial: int = 0,
    **bar: Any,
) -> Any:
    """tqdm on a terminal (``bar``: its options), else plain periodic lines (module docstring)."""
    if os.environ.get("TQDM_DISABLE", "").lower() in ("1", "true", "yes"):
        return _Silent(iterable, total, desc, unit, initial)
    if sys.stderr.isatty():
        return tqdm(iterable, total=total, desc=desc, unit=unit, initial=initial, **bar)
    return PlainProgress(iterable, total, desc, unit, initial)
