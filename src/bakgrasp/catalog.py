"""Object categories, tasks, named parts and the task ↔ part suitability of the paper's dataset.

The paper (Antonova et al. 2018, Fig. "Objects, tasks and grasp requirements") labels 13 categories for
6 tasks:

=========  ============================  =============================
task       object classes                grasp requirement
=========  ============================  =============================
handover   all objects                   leave the handle(s) clear
screw      screwdriver                   avoid the shaft
cut        knife, scissors               avoid the blade(s)
pour       bottle, can, mug, wine_glass  avoid the opening area
support    pan, spatula, spoon, fork     avoid the supporting area
pound      hammer                        avoid the hammer head
=========  ============================  =============================

A grasp point is *suitable* for a task when it lies on a part that the requirement leaves free:
``suitable_parts(category, task) = parts(category) − avoid(category, task)``.  Tasks outside the table
do not apply to the category (their labels are masked, not negative).

Sizes are the largest extent of the object along its principal axes, in metres, chosen from common
household items (a 0.33 l can is 0.115 m tall, a chef's knife 0.30 m long, a frying pan with its handle
0.45 m); objects are scaled to a size drawn uniformly from their category's range.
"""

from __future__ import annotations

from dataclasses import dataclass, field

TASKS: tuple[str, ...] = ("handover", "screw", "cut", "pour", "support", "pound")
"""Task order of the one-hot vector fed to the network."""

TASK_INDEX: dict[str, int] = {t: i for i, t in enumerate(TASKS)}


@dataclass(frozen=True)
class Category:
    """One object category: its parts (order = part id), size range and what each task must avoid."""

    name: str
    parts: tuple[str, ...]
    size_range: tuple[float, float]
    avoid: dict[str, frozenset[str]] = field(default_factory=dict)
    """task → parts unsuitable for the task; the keys are exactly the tasks that apply."""

    @property
    def tasks(self) -> tuple[str, ...]:
        """Applicable tasks, in one-hot order."""
        return tuple(t for t in TASKS if t in self.avoid)

    def part_id(self, part: str) -> int:
        try:
            return self.parts.index(part)
        except ValueError:
            raise KeyError(f"category {self.name!r} has no part {part!r} (parts: {', '.join(self.parts)})") from None

    def suitable_parts(self, task: str) -> frozenset[str]:
        """Parts on which a grasp point is suitable for ``task``; raises for a task that does not apply."""
        if task not in self.avoid:
            raise KeyError(f"task {task!r} does not apply to category {self.name!r} (tasks: {', '.join(self.tasks)})")
        return frozenset(self.parts) - self.avoid[task]

    def suitability_matrix(self) -> "list[list[int]]":
        """[n_parts][6] with 1 = suitable, 0 = unsuitable, -1 = task does not apply (masked)."""
        rows = []
        for part in self.parts:
            row = []
            for task in TASKS:
                row.append(-1 if task not in self.avoid else int(part in self.suitable_parts(task)))
            rows.append(row)
        return rows


def _c(name: str, parts: tuple[str, ...], size: tuple[float, float], **avoid: tuple[str, ...]) -> Category:
    for task, bad in avoid.items():
        assert task in TASKS, task
        assert set(bad) <= set(parts), (name, task, bad)
    return Category(name, parts, size, {t: frozenset(v) for t, v in avoid.items()})


# For handover the receiver takes the handle, so the robot must grasp elsewhere. Categories without a
# handle (can) have no part to leave clear: every part is suitable for handover.
CATEGORIES: dict[str, Category] = {
    c.name: c
    for c in (
        _c("bottle", ("body", "neck", "cap"), (0.18, 0.32), handover=("neck",), pour=("neck", "cap")),
        _c("can", ("body", "top", "bottom"), (0.10, 0.17), handover=(), pour=("top",)),
        _c("mug", ("body", "rim", "handle"), (0.08, 0.13), handover=("handle",), pour=("rim",)),
        _c("wine_glass", ("rim", "bowl", "stem", "base"), (0.15, 0.23), handover=("stem",), pour=("rim",)),
        _c("knife", ("blade", "handle"), (0.18, 0.32), handover=("handle",), cut=("blade",)),
        _c("scissors", ("blades", "pivot", "handles"), (0.14, 0.23), handover=("handles",), cut=("blades",)),
        _c("screwdriver", ("handle", "shaft", "tip"), (0.14, 0.26), handover=("handle",), screw=("shaft", "tip")),
        _c("pan", ("body", "handle"), (0.32, 0.50), handover=("handle",), support=("body",)),
        _c("spatula", ("head", "handle"), (0.25, 0.36), handover=("handle",), support=("head",)),
        _c("spoon", ("bowl", "handle"), (0.14, 0.21), handover=("handle",), support=("bowl",)),
        _c("fork", ("tines", "handle"), (0.15, 0.21), handover=("handle",), support=("tines",)),
        _c("hammer", ("head", "handle"), (0.24, 0.36), handover=("handle",), pound=("head",)),
        _c("pen", ("tip", "grip", "barrel"), (0.13, 0.16), handover=("grip",)),
    )
}

CATEGORY_NAMES: tuple[str, ...] = tuple(CATEGORIES)


def get(name: str) -> Category:
    """The category called ``name``; the error lists the known names."""
    try:
        return CATEGORIES[name]
    except KeyError:
        raise KeyError(f"unknown category {name!r} (known: {', '.join(CATEGORY_NAMES)})") from None


def applicable_tasks(category: str) -> tuple[str, ...]:
    return get(category).tasks


def task_mask(category: str) -> list[bool]:
    """Six booleans in one-hot order: which tasks apply to ``category``."""
    applies = set(get(category).tasks)
    return [t in applies for t in TASKS]


def markdown() -> str:
    """The catalog as Markdown tables (docs/catalog.md is this text; a test keeps them equal)."""
    lines = ["| category | parts (id order) | size range (m, largest extent) | tasks |", "|---|---|---|---|"]
    for c in CATEGORIES.values():
        lines.append(
            f"| {c.name} | {', '.join(c.parts)} | {c.size_range[0]:.2f}–{c.size_range[1]:.2f} | {', '.join(c.tasks)} |"
        )
    lines += ["", "| category | task | suitable parts (grasp point allowed) | avoided parts |", "|---|---|---|---|"]
    for c in CATEGORIES.values():
        for t in c.tasks:
            ok = [p for p in c.parts if p in c.suitable_parts(t)]
            bad = [p for p in c.parts if p in c.avoid[t]]
            lines.append(f"| {c.name} | {t} | {', '.join(ok)} | {', '.join(bad) or '—'} |")
    return "\n".join(lines) + "\n"


# ---------------------------------------------------------------------------------------------------------
# The procedural library's structural variants of each category (bakgrasp.objects.generators builds each one)

VARIANTS: dict[str, tuple[str, ...]] = {
    "bottle": ("wine", "water", "square"),
    "can": ("soda", "slim", "food", "tuna", "tapered", "oval", "aerosol"),
    "mug": ("round", "square", "d_handle", "tapered_round"),
    "wine_glass": ("tulip", "flute", "coupe"),
    "knife": ("chef", "paring", "bread", "cleaver", "fillet"),
    "scissors": ("symmetric", "asymmetric", "kitchen"),
    "screwdriver": ("flat", "phillips", "stubby"),
    "pan": ("frying", "saucepan", "paella"),
    "spatula": ("flat", "slotted", "turner"),
    "spoon": ("tea", "table", "soup"),
    "fork": ("three_tine", "four_tine", "salad"),
    "hammer": ("claw", "ball_peen", "mallet"),
    "pen": ("click", "capped", "marker", "pencil", "highlighter"),
}


# ---------------------------------------------------------------------------------------------------------
# The everyday objects (EOD) of the paper's robot experiments, with the tasks each was tried for (Table 3);
# bakgrasp.emulate.eod makes their stand-ins and their hidden physics


@dataclass(frozen=True)
class EODObject:
    name: str
    category: str
    variant: str  # the generator variant (objects.generators.VARIANTS)
    tasks: tuple[str, ...]
    mass: tuple[float, float]  # kg
    heavy_part: str | None
    rgba: tuple[float, float, float, float]
    upright: bool = False  # stands on its base (mugs, pans) rather than lying flat


EOD: dict[str, EODObject] = {
    o.name: o
    for o in (
        EODObject(
            "black_pan", "pan", "frying", ("handover", "support"), (0.30, 0.45), "body", (0.1, 0.1, 0.1, 1), True
        ),
        EODObject(
            "white_pan", "pan", "frying", ("handover", "support"), (0.25, 0.40), "body", (0.9, 0.9, 0.9, 1), True
        ),
        EODObject("knife", "knife", "chef", ("cut",), (0.06, 0.12), "blade", (0.7, 0.7, 0.75, 1)),
        EODObject("red_screwdriver", "screwdriver", "phillips", ("screw",), (0.05, 0.10), None, (0.8, 0.1, 0.1, 1)),
        EODObject("black_screwdriver", "screwdriver", "flat", ("screw",), (0.05, 0.10), None, (0.15, 0.15, 0.15, 1)),
        EODObject("spatula", "spatula", "turner", ("handover", "support"), (0.05, 0.10), None, (0.2, 0.2, 0.2, 1)),
        EODObject("red_hammer", "hammer", "claw", ("handover", "pound"), (0.30, 0.45), "head", (0.8, 0.15, 0.1, 1)),
        EODObject(
            "black_hammer", "hammer", "ball_peen", ("handover", "pound"), (0.30, 0.45), "head", (0.15, 0.15, 0.15, 1)
        ),
        EODObject("pen", "pen", "click", ("handover",), (0.01, 0.02), None, (0.1, 0.2, 0.7, 1)),
        EODObject("mug", "mug", "round", ("handover", "pour"), (0.25, 0.35), None, (0.9, 0.85, 0.7, 1), True),
    )
}


def parse_pairs(spec: str | list[str]) -> list[tuple[str, str]]:
    """``"all"`` or a list of ``"<object>/<task>"`` → [(object, task)], checked against the EOD table."""
    items = list(ALL_PAIRS) if spec == "all" else list(spec)
    out = []
    for item in items:
        name, _, task = str(item).partition("/")
        if name not in EOD:
            raise ValueError(f"emulate.pairs: unknown object {name!r} in {item!r} (known: {', '.join(EOD)})")
        if task not in EOD[name].tasks:
            raise ValueError(f"emulate.pairs: {item!r}: the paper pairs {name} with {', '.join(EOD[name].tasks)}")
        get(EOD[name].category).suitable_parts(task)  # raises if the catalog disagrees
        out.append((name, task))
    if not out:
        raise ValueError("emulate.pairs is empty")
    return out


ALL_PAIRS: tuple[str, ...] = tuple(f"{o.name}/{t}" for o in EOD.values() for t in o.tasks)


if __name__ == "__main__":
    print(markdown(), end="")
