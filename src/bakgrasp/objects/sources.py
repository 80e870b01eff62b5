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

import os
import re
import stat
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .. import catalog
from ..errors import ConfigError
from ..io import file_sha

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
    fingerprint: str = ""  # content hash of a source file (and its labels): a changed file is re-ingested

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class Skip:
    path: str
    reason: str


def selected_categories(objects: Any) -> list[str]:
    cats = objects.categories
    return list(catalog.CATEGORY_NAMES) if cats == "all" else list(cats)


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


def list_units(
    objects: Any, previous: dict[str, str] | None = None, used: dict[str, str] | None = None
) -> tuple[list[Unit], list[Skip]]:
    """The work units ``objects`` (the typed section) asks for, and what was refused before any mesh was
    read.  ``previous`` maps ``"<path>|<size>|<mtime_ns>"`` to a content hash already computed, so an
    unchanged file is not read again; ``used`` receives the entries of this scan's files."""
    seed = int(objects.seed)
    cats = selected_categories(objects)
    per_cat, total = objects.per_category, objects.total
    if objects.source == "procedural":
        counts = category_counts(cats, int(per_cat), total)
        units = [
            Unit(f"{c}_{i:04d}", c, "procedural", object_seed(seed, c, i), index=i)
            for c in cats
            for i in range(counts[c])
        ]
        return units, []
    if not objects.root:
        raise ConfigError(
            f"objects.root is not set: point it at your copy, e.g. objects={objects.source} "
            f"objects.root=/data/{'ModelNet40' if objects.source == 'files' else 'ShapeNetCore.v2'}"
        )
    rootp = Path(str(objects.root)).expanduser()
    if not rootp.is_dir():
        raise ConfigError(f"objects.root={str(rootp)!r} is not a folder")
    rootp = rootp.resolve()
    found, skipped = (
        _scan_files(rootp, objects, cats) if objects.source == "files" else _scan_shapenet(rootp, objects, cats)
    )
    units: list[Unit] = []
    taken: dict[str, int] = {}
    used_ids: set[str] = set()
    for cat, path, shown in found:
        if per_cat is not None and taken.get(cat, 0) >= int(per_cat):
            continue
        if total is not None and len(units) >= int(total):
            break
        rel = shown.relative_to(rootp)
        oid = _slug(f"{cat}_{'_'.join(rel.with_suffix('').parts[1:])}")
        base, k = oid, 1
        while oid in used_ids:
            k += 1
            oid = f"{base}-{k}"
        used_ids.add(oid)
        units.append(
            Unit(
                oid,
                cat,
                objects.source,
                object_seed(seed, cat, taken.get(cat, 0)),
                index=taken.get(cat, 0),
                path=str(path),
                fingerprint=content_hash(path, previous, used),
            )
        )
        taken[cat] = taken.get(cat, 0) + 1
    return units, skipped


def content_hash(path: Path, previous: dict[str, str] | None = None, used: dict[str, str] | None = None) -> str:
    """sha256 of a file's bytes (and of its part-label file beside it), reused from ``previous`` while the
    files' sizes and modification times are unchanged; ``used`` receives the entry."""
    lab = path.with_name(path.stem + LABEL_SUFFIX)
    key = "|".join(f"{p}|{st.st_size}|{st.st_mtime_ns}" for p in (path, lab) if p.is_file() for st in (p.stat(),))
    if previous and key in previous:
        if used is not None:
            used[key] = previous[key]
        return previous[key]
    digest = file_sha(*(p for p in (path, lab) if p.is_file()), digits=20, names=True)
    if used is not None:
        used[key] = digest
    return digest


def walk_meshes(root: Path, folder: Path, exts: tuple[str, ...]) -> tuple[list[tuple[Path, Path]], list[Skip]]:
    """Mesh files under ``folder``: (real path, path as found) pairs, sorted, and what was passed over.

    Symbolic links are resolved: a link that is broken, points outside ``root`` or back into a folder
    already walked (a loop, ``cup -> .``) is listed under the skipped with the reason, and a file reachable
    twice is taken once.  Hidden entries, FIFOs, sockets and devices are listed too, never dropped silently."""
    files: list[tuple[Path, Path]] = []
    skipped: list[Skip] = []
    seen_dirs: set[Path] = set()
    seen_files: dict[Path, Path] = {}

    def visit(d: Path, shown: Path) -> None:
        real = d.resolve()
        if real in seen_dirs:
            skipped.append(
                Skip(str(shown), f"folder already scanned as {real} (a symbolic-link loop or a second link to it)")
            )
            return
        seen_dirs.add(real)
        for entry in sorted(d.iterdir(), key=lambda p: p.name):
            s = shown / entry.name
            why = _refuse(entry, root)
            if why:
                skipped.append(Skip(str(s), why))
            elif entry.is_dir():
                visit(entry, s)
            elif entry.name.endswith(LABEL_SUFFIX):
                continue
            elif entry.suffix.lower() not in exts:
                skipped.append(
                    Skip(
                        str(s),
                        f"unsupported extension {entry.suffix or '(none)'!r} (expected one of {', '.join(exts)})",
                    )
                )
            else:
                r = entry.resolve()
                if r in seen_files:
                    skipped.append(Skip(str(s), f"the same file as {seen_files[r]} (reachable twice): taken once"))
                else:
                    seen_files[r] = s
                    files.append((r, s))

    why = _refuse(folder, root, top=True)
    if why:
        return [], [Skip(str(folder), why)]
    visit(folder, folder)
    return files, skipped


def _refuse(p: Path, root: Path, top: bool = False) -> str | None:
    """Why an entry of the dataset folder is not walked (None: walk it)."""
    if p.name.startswith("."):
        return "hidden entry (name starts with a dot)"
    if p.is_symlink():
        try:
            target = p.resolve(strict=True)
        except (FileNotFoundError, RuntimeError, OSError):
            return f"broken symbolic link (-> {os.readlink(p)})"
        if not target.is_relative_to(root):
            return f"symbolic link to {target}, outside objects.root"
        if target.is_dir() and (p.parent.resolve().is_relative_to(target) or (top and target == root)):
            return f"symbolic link loop (-> {target}, a folder above it)"
    mode = p.stat().st_mode
    if not (stat.S_ISDIR(mode) or stat.S_ISREG(mode)):
        kind = "a FIFO" if stat.S_ISFIFO(mode) else "a socket" if stat.S_ISSOCK(mode) else "a device"
        return f"not a regular file ({kind})"
    return None


def _top_folders(root: Path, skipped: list[Skip]):
    """The entries of the dataset root in name order, the refused ones (:func:`_refuse`) listed in ``skipped``."""
    for entry in sorted(root.iterdir(), key=lambda p: p.name):
        why = _refuse(entry, root, top=True)
        if why:
            skipped.append(Skip(str(entry), why))
        else:
            yield entry


def _scan_files(root: Path, objects: Any, cats: list[str]) -> tuple[list[tuple[str, Path, Path]], list[Skip]]:
    cmap = dict(objects.category_map)
    exts = tuple("." + e.lower().lstrip(".") for e in objects.extensions)
    found: list[tuple[str, Path, Path]] = []
    skipped: list[Skip] = []
    for folder in _top_folders(root, skipped):
        if not folder.is_dir():
            skipped.append(Skip(str(folder), "a file at the top level (meshes go in <root>/<category>/)"))
            continue
        cat = cmap.get(folder.name, folder.name)
        if cat not in catalog.CATEGORIES:
            skipped.append(
                Skip(
                    str(folder),
                    f"unknown category folder {folder.name!r} "
                    f"(known: {', '.join(catalog.CATEGORY_NAMES)}; map it in objects.category_map)",
                )
            )
            continue
        if cat not in cats:
            continue
        files, skip = walk_meshes(root, folder, exts)
        skipped += skip
        found += [(cat, real, shown) for real, shown in files]
    return _once(found, skipped)


def _once(found: list[tuple[str, Path, Path]], skipped: list[Skip]) -> tuple[list[tuple[str, Path, Path]], list[Skip]]:
    """A file reachable from two category folders is taken once (the first)."""
    out, first = [], {}
    for cat, real, shown in found:
        if real in first:
            skipped.append(Skip(str(shown), f"the same file as {first[real]} (reachable twice): taken once"))
            continue
        first[real] = shown
        out.append((cat, real, shown))
    return out, skipped


def _scan_shapenet(root: Path, objects: Any, cats: list[str]) -> tuple[list[tuple[str, Path, Path]], list[Skip]]:
    synsets = {str(k): v for k, v in objects.synsets.items()}
    found: list[tuple[str, Path, Path]] = []
    skipped: list[Skip] = []
    for folder in _top_folders(root, skipped):
        if not folder.is_dir():
            continue
        cat = synsets.get(folder.name)
        if cat is None:
            skipped.append(
                Skip(
                    str(folder),
                    f"synset {folder.name!r} is not in objects.synsets "
                    f"(mapped: {', '.join(sorted(synsets)) or 'none'})",
                )
            )
            continue
        if cat not in cats:
            continue
        for model in sorted(folder.iterdir(), key=lambda p: p.name):
            why = _refuse(model, root)
            if why:
                skipped.append(Skip(str(model), why))
                continue
            if not model.is_dir():
                continue
            for cand in (model / "models" / "model_normalized.obj", model / "model.obj"):
                if cand.is_file() and not _refuse(cand, root):
                    found.append((cat, cand.resolve(), cand))
                    break
            else:
                skipped.append(Skip(str(model), "no models/model_normalized.obj or model.obj in the model folder"))
    return _once(found, skipped)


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
            return None, (
                f"{lab_path}:{ln}: {tok!r} is not a part of {category} ({', '.join(cat.parts)}); task labels masked"
            )
    if len(ids) != n_faces:
        return None, f"{lab_path}: {len(ids)} labels for {n_faces} faces; task labels masked"
    return np.asarray(ids, dtype=np.int16), None


def obj_polygons(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """An OBJ file's (vertices [V, 3], triangles [F, 3], the file face each triangle came from [F]): every
    polygon fanned from its first vertex, in file order — so labels given per file face (a quad one line)
    map onto the triangles.  None when the file has no polygon faces or cannot be read this way."""
    verts: list[list[float]] = []
    tris: list[tuple[int, int, int]] = []
    owner: list[int] = []
    n_poly = 0
    try:
        with open(path, encoding="utf-8", errors="replace") as f:
            for line in f:
                parts = line.split()
                if not parts:
                    continue
                if parts[0] == "v":
                    verts.append([float(v) for v in parts[1:4]])
                elif parts[0] == "f":
                    idx = [int(t.split("/")[0]) for t in parts[1:]]
                    idx = [i - 1 if i > 0 else len(verts) + i for i in idx]
                    for k in range(1, len(idx) - 1):
                        tris.append((idx[0], idx[k], idx[k + 1]))
                        owner.append(n_poly)
                    n_poly += 1
    except (OSError, ValueError):
        return None
    V, F = np.asarray(verts, dtype=np.float64).reshape(-1, 3), np.asarray(tris, dtype=np.int64).reshape(-1, 3)
    if len(F) == 0 or F.min() < 0 or F.max() >= len(V):
        return None
    return V, F, np.asarray(owner, dtype=np.int64)
