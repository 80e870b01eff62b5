"""Where objects come from: the procedural library (default) or a copy of a real mesh dataset.

``objects.source`` selects one:

* ``procedural`` — ``objects.per_category`` objects of every category in ``objects.categories``
  (``all`` = the 13), capped at ``objects.total`` overall.  Object *i* of a category is generated from
  ``SeedSequence([seed, category index, i])``, so adding objects never changes the existing ones.
* ``files`` — a folder laid out ``<root>/<category>/**/<name>.<ext>`` (ModelNet40's layout, including
  its ``train/`` and ``test/`` subfolders); ``.obj .off .stl .ply``.  Folder names go through
  ``objects.category_map`` (e.g. ``cup: mug``) before they are matched to the catalog.
* ``shapenet`` — ShapeNetCore: ``<root>/<synset>/<model_id>/models/model_normalized.obj`` (v2) or
  ``<root>/<synset>/<model_id>/model.obj`` (v1); ``objects.synsets`` maps synset ids to categories.

Part labels for an imported mesh come from ``<mesh stem>.parts.txt`` beside it: one line per face, in
the face order of the file, each line a part name of the category (``handle``) or its index (``2``);
blank lines and lines starting with ``#`` are ignored.  Without that file the object is kept for
stability learning and its task labels are masked (``labelled = False``).
"""
from __future__ import annotations

import re
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf

from .. import catalog

MESH_EXTENSIONS = (".obj", ".off", ".stl", ".ply")
LABEL_SUFFIX = ".parts.txt"


@dataclass(frozen=True)
class Unit:
    """One object to make: what ingest hands to a worker (picklable)."""

    object_id: str
    category: str
    source: str
    seed: int
    index: int = 0
    path: str = ""
    variant: str = ""
    fingerprint: str = ""  # size + mtime of a source file: a changed file is re-ingested

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class Skip:
    path: str
    reason: str


def selected_categories(cfg: DictConfig) -> list[str]:
    cats = OmegaConf.select(cfg, "objects.categories", default="all")
    if cats in (None, "all"):
        return list(catalog.CATEGORY_NAMES)
    if isinstance(cats, str):
        cats = [cats]
    names = list(cats)
    unknown = [c for c in names if c not in catalog.CATEGORIES]
    if unknown:
        raise ValueError(f"objects.categories: unknown {', '.join(map(repr, unknown))} "
                         f"(known: {', '.join(catalog.CATEGORY_NAMES)})")
    return names


def category_counts(categories: list[str], per_category: int, total: int | None) -> dict[str, int]:
    """``per_category`` each, then trimmed round-robin from the last category until ``total`` holds."""
    counts = {c: int(per_category) for c in categories}
    if total is not None:
        total = int(total)
        k = len(categories) - 1
        while sum(counts.values()) > total and any(counts.values()):
            c = categories[k % len(categories)]
            if counts[c] > 0:
                counts[c] -= 1
            k -= 1
    return counts


def object_seed(seed: int, category: str, index: int) -> int:
    ss = np.random.SeedSequence([int(seed), catalog.CATEGORY_NAMES.index(category), int(index)])
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def _slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", text).strip("-") or "x"


def list_units(cfg: DictConfig) -> tuple[list[Unit], list[Skip]]:
    """The work units the config asks for, and what was refused before any mesh was read."""
    source = OmegaConf.select(cfg, "objects.source", default="procedural")
    seed = int(OmegaConf.select(cfg, "objects.seed", default=OmegaConf.select(cfg, "seed", default=0)))
    cats = selected_categories(cfg)
    per_cat = OmegaConf.select(cfg, "objects.per_category", default=None)
    total = OmegaConf.select(cfg, "objects.total", default=None)
    if source == "procedural":
        if per_cat is None:
            raise ValueError("objects.per_category must be set for objects.source=procedural")
        counts = category_counts(cats, int(per_cat), total)
        units = [Unit(f"{c}_{i:04d}", c, "procedural", object_seed(seed, c, i), index=i)
                 for c in cats for i in range(counts[c])]
        return units, []
    if source in ("files", "shapenet"):
        root = OmegaConf.select(cfg, "objects.root", default=None)
        if not root:
            raise ValueError(f"objects.root is not set: point it at your copy, e.g. objects={source} "
                             f"objects.root=/data/{'ModelNet40' if source == 'files' else 'ShapeNetCore.v2'}")
        rootp = Path(str(root)).expanduser()
        if not rootp.is_dir():
            raise ValueError(f"objects.root={str(rootp)!r} is not a folder")
        found, skipped = (_scan_files(rootp, cfg, cats) if source == "files" else _scan_shapenet(rootp, cfg, cats))
        units: list[Unit] = []
        taken: dict[str, int] = {}
        used_ids: set[str] = set()
        for cat, path in found:
            if per_cat is not None and taken.get(cat, 0) >= int(per_cat):
                continue
            if total is not None and len(units) >= int(total):
                break
            rel = path.relative_to(rootp)
            oid = _slug(f"{cat}_{'_'.join(rel.with_suffix('').parts[1:])}")
            base, k = oid, 1
            while oid in used_ids:
                k += 1
                oid = f"{base}-{k}"
            used_ids.add(oid)
            st = path.stat()
            units.append(Unit(oid, cat, source, object_seed(seed, cat, taken.get(cat, 0)), index=taken.get(cat, 0),
                              path=str(path), fingerprint=f"{st.st_size}:{int(st.st_mtime_ns)}"))
            taken[cat] = taken.get(cat, 0) + 1
        return units, skipped
    raise ValueError(f"objects.source={source!r} is not one of procedural, files, shapenet")


def _scan_files(root: Path, cfg: DictConfig, cats: list[str]) -> tuple[list[tuple[str, Path]], list[Skip]]:
    cmap = dict(OmegaConf.select(cfg, "objects.category_map", default={}) or {})
    raw = OmegaConf.select(cfg, "objects.extensions", default=None) or [e[1:] for e in MESH_EXTENSIONS]
    if not all(isinstance(e, str) for e in raw):
        raise ValueError(f"objects.extensions must be strings, got {list(raw)} (quote them: YAML reads off as false)")
    exts = tuple("." + e.lower().lstrip(".") for e in raw)
    found: list[tuple[str, Path]] = []
    skipped: list[Skip] = []
    for folder in sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")):
        cat = cmap.get(folder.name, folder.name)
        if cat not in catalog.CATEGORIES:
            skipped.append(Skip(str(folder), f"unknown category folder {folder.name!r} "
                                             f"(known: {', '.join(catalog.CATEGORY_NAMES)}; map it in objects.category_map)"))
            continue
        if cat not in cats:
            continue
        for f in sorted(p for p in folder.rglob("*") if p.is_file()):
            if f.name.endswith(LABEL_SUFFIX) or f.name.startswith("."):
                continue
            if f.suffix.lower() not in exts:
                skipped.append(Skip(str(f), f"unsupported extension {f.suffix or '(none)'!r} "
                                            f"(expected one of {', '.join(exts)})"))
                continue
            found.append((cat, f))
    return found, skipped


def _scan_shapenet(root: Path, cfg: DictConfig, cats: list[str]) -> tuple[list[tuple[str, Path]], list[Skip]]:
    synsets = {str(k): v for k, v in (OmegaConf.select(cfg, "objects.synsets", default={}) or {}).items()}
    found: list[tuple[str, Path]] = []
    skipped: list[Skip] = []
    for folder in sorted(p for p in root.iterdir() if p.is_dir() and not p.name.startswith(".")):
        cat = synsets.get(folder.name)
        if cat is None:
            skipped.append(Skip(str(folder), f"synset {folder.name!r} is not in objects.synsets "
                                             f"(mapped: {', '.join(sorted(synsets)) or 'none'})"))
            continue
        if cat not in catalog.CATEGORIES:
            skipped.append(Skip(str(folder), f"objects.synsets maps {folder.name} to unknown category {cat!r}"))
            continue
        if cat not in cats:
            continue
        for model in sorted(p for p in folder.iterdir() if p.is_dir()):
            for cand in (model / "models" / "model_normalized.obj", model / "model.obj"):
                if cand.is_file():
                    found.append((cat, cand))
                    break
            else:
                skipped.append(Skip(str(model), "no models/model_normalized.obj or model.obj in the model folder"))
    return found, skipped


def read_labels(mesh_path: Path, category: str, n_faces: int) -> tuple[np.ndarray | None, str | None]:
    """Per-face part ids from ``<stem>.parts.txt`` beside the mesh: (labels, None) or (None, why not)."""
    lab_path = mesh_path.with_name(mesh_path.stem + LABEL_SUFFIX)
    if not lab_path.is_file():
        return None, None
    cat = catalog.get(category)
    ids = []
    try:
        lines = lab_path.read_text(encoding="utf-8").splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        return None, f"{lab_path}: unreadable label file ({exc}); task labels masked"
    for ln, line in enumerate(lines, 1):
        tok = line.strip()
        if not tok or tok.startswith("#"):
            continue
        if tok.lstrip("-").isdigit():
            v = int(tok)
            if not 0 <= v < len(cat.parts):
                return None, f"{lab_path}:{ln}: part index {v} out of range 0..{len(cat.parts) - 1}; task labels masked"
            ids.append(v)
        elif tok in cat.parts:
            ids.append(cat.parts.index(tok))
        else:
            return None, (f"{lab_path}:{ln}: {tok!r} is not a part of {category} ({', '.join(cat.parts)}); "
                          "task labels masked")
    if len(ids) != n_faces:
        return None, f"{lab_path}: {len(ids)} labels for {n_faces} faces; task labels masked"
    return np.asarray(ids, dtype=np.int16), None
