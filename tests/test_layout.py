"""The house rules of the package layout, read from the source (CONTRIBUTING.md, "Where code goes").

* the core (the top-level modules but the CLI) imports nothing of the wings or the pipeline;
* the domain wings import the core and the wings below them, in one order, and never the pipeline;
* ``bakgrasp.pipeline`` (stage orchestration, tracking, metrics files, plot data, the generated pages) may
  import everything but the CLI; nothing but the pipeline imports it;
* no module imports the CLI, and the module-level imports have no cycle;
* an import inside a function says why on the line above (``# lazy: …``).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "src" / "bakgrasp"
WINGS = ("objects", "sim", "bo", "planner", "learn", "emulate")  # each may import the ones before it


def _module(path: Path) -> str:
    parts = list(path.relative_to(PKG.parent).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> list[tuple[str, int, bool]]:
    """(imported bakgrasp module, line, at module level) of every import in ``path``."""
    name = _module(path)
    package = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
    tree = ast.parse(path.read_text())
    top = {id(n) for n in tree.body}
    for n in tree.body:
        if isinstance(n, (ast.If, ast.Try)):
            top |= {id(m) for m in ast.walk(n)}
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            targets = [mod] + [f"{mod}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        else:
            continue
        known = [t for t in targets if t.startswith("bakgrasp") and _exists(t)]
        if known:
            out.append((max(known, key=len), node.lineno, id(node) in top))
    return out


def _exists(module: str) -> bool:
    rel = Path(*module.split(".")[1:])
    return (PKG / rel).with_suffix(".py").is_file() or (PKG / rel / "__init__.py").is_file()


def _place(module: str) -> str:
    """core | a wing's name | pipeline | cli."""
    parts = module.split(".")
    if len(parts) == 1:
        return "core"
    if parts[1] == "cli":
        return "cli"
    if parts[1] in (*WINGS, "pipeline"):
        return parts[1]
    return "core"


def _allowed(src: str, dst: str) -> bool:
    if dst == "cli":
        return False
    if src in ("pipeline", "cli"):
        return src == "pipeline" or dst != "pipeline"
    if dst == "pipeline":
        return False
    if src == "core":
        return dst == "core"
    return dst == "core" or WINGS.index(dst) <= WINGS.index(src)


FILES = sorted(PKG.rglob("*.py"))
EDGES = {f: _imports(f) for f in FILES}


def test_the_layout_is_what_the_rules_are_written_for():
    assert (PKG / "pipeline").is_dir() and all((PKG / w).is_dir() for w in WINGS)
    assert {_place(_module(f)) for f in FILES} == {"core", "cli", "pipeline", *WINGS}
    assert sum(len(e) for e in EDGES.values()) > 200  # the parser sees the imports


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.relative_to(PKG).as_posix())
def test_imports_go_down_the_house(path):
    src = _place(_module(path))
    wrong = [f"line {line}: {dst}" for dst, line, _ in EDGES[path] if not _allowed(src, _place(dst))]
    assert not wrong, f"{_module(path)} ({src}) may not import: {wrong}"


def test_the_rule_refuses_what_it_should():
    assert not _allowed("sim", "emulate") and not _allowed("learn", "pipeline") and not _allowed("core", "sim")
    assert not _allowed("pipeline", "cli") and not _allowed("cli", "pipeline")
    assert _allowed("pipeline", "emulate") and _allowed("emulate", "sim") and _allowed("learn", "planner")


def test_no_import_cycle_at_module_level():
    graph = {
        _module(f): {d if _exists(d) else d.rsplit(".", 1)[0] for d, _, top in EDGES[f] if top} - {_module(f)}
        for f in FILES
    }
    seen: dict[str, int] = {}  # 1 = on the path, 2 = done

    def visit(node: str, path: list[str]) -> list[str] | None:
        seen[node] = 1
        for nxt in sorted(graph.get(node, ())):
            if nxt.startswith(node + ".") or node.startswith(nxt + "."):
                continue  # a package and its own modules
            if seen.get(nxt) == 1:
                return [*path, nxt]
            if nxt not in seen and (cycle := visit(nxt, [*path, nxt])):
                return cycle
        seen[node] = 2
        return None

    for start in sorted(graph):
        if start not in seen and (cycle := visit(start, [start])):
            pytest.fail(" → ".join(cycle))


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.relative_to(PKG).as_posix())
def test_an_import_inside_a_function_says_why(path):
    lines = path.read_text().splitlines()
    tree = ast.parse(path.read_text())
    top = {id(n) for n in tree.body}
    for n in tree.body:
        if isinstance(n, (ast.If, ast.Try)):
            top |= {id(m) for m in ast.walk(n)}
    imports = [n for n in ast.walk(tree) if isinstance(n, (ast.Import, ast.ImportFrom))]
    nested = sorted(n.lineno for n in imports if id(n) not in top)
    bare = []
    for line in nested:
        above = [lines[k].strip() for k in range(line - 2, -1, -1)]
        # the comment may head a run of imports
        run = next((a for a in above if not a.startswith(("import ", "from "))), "")
        if "# lazy" not in lines[line - 1] and not run.startswith("# lazy"):
            bare.append(line)
    assert not bare, f"{path.name}: imports inside functions without a '# lazy: why' comment at lines {bare}"
