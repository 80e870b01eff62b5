"""Figures for people: matplotlib on the Agg backend, PNGs written atomically."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from .io import atomic_path


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the non-interactive Agg backend (stages run headless)."""
    # lazy: the Agg backend is chosen before pyplot is first imported
    import matplotlib

    matplotlib.use("Agg")
    # lazy: only now that the backend is set
    import matplotlib.pyplot as plt

    return plt


def save_png(fig: Any, path: str | os.PathLike, **savefig: Any) -> Path:
    """Write ``fig`` to ``path`` atomically (temp file + rename) and close it."""
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(out) as tmp:
        fig.savefig(tmp, format="png", **savefig)
    pyplot().close(fig)
    return out
