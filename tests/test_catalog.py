from bakgrasp import catalog

PAPER_TABLE = {  # task -> object classes (the paper's "Objects, tasks and grasp requirements")
    "handover": set(catalog.CATEGORY_NAMES),
    "screw": {"screwdriver"},
    "cut": {"knife", "scissors"},
    "pour": {"bottle", "can", "mug", "wine_glass"},
    "support": {"pan", "spatula", "spoon", "fork"},
    "pound": {"hammer"},
}


def test_thirteen_categories_six_tasks_in_one_hot_order():
    assert len(catalog.CATEGORIES) == 13
    assert catalog.TASKS == ("handover", "screw", "cut", "pour", "support", "pound")
    assert [catalog.TASK_INDEX[t] for t in catalog.TASKS] == list(range(6))


def test_applicability_matches_the_paper_table():
    for task, classes in PAPER_TABLE.items():
        got = {c for c in catalog.CATEGORY_NAMES if task in catalog.applicable_tasks(c)}
        assert got == classes, task


def test_requirements_avoid_the_named_parts():
    assert "handle" not in catalog.get("mug").suitable_parts("handover")
    assert catalog.get("screwdriver").suitable_parts("screw") == {"handle"}
    assert "blade" not in catalog.get("knife").suitable_parts("cut")
    assert "blades" not in catalog.get("scissors").suitable_parts("cut")
    assert "rim" not in catalog.get("mug").suitable_parts("pour")
    assert catalog.get("pan").suitable_parts("support") == {"handle"}
    assert catalog.get("hammer").suitable_parts("pound") == {"handle"}
    assert "head" in catalog.get("hammer").suitable_parts("handover")


def test_every_applicable_task_has_a_suitable_part():
    for cat in catalog.CATEGORIES.values():
        for task in cat.tasks:
            assert cat.suitable_parts(task), (cat.name, task)


def test_masks_and_errors():
    assert catalog.task_mask("hammer") == [True, False, False, False, False, True]
    m = catalog.get("pan").suitability_matrix()
    assert m[catalog.get("pan").part_id("body")][catalog.TASK_INDEX["support"]] == 0
    assert m[0][catalog.TASK_INDEX["pound"]] == -1
    for bad in (
        lambda: catalog.get("chair"),
        lambda: catalog.get("pan").suitable_parts("pound"),
        lambda: catalog.get("pan").part_id("lid"),
    ):
        try:
            bad()
        except KeyError as e:
            assert "known" in str(e) or "tasks" in str(e) or "parts" in str(e)
        else:
            raise AssertionError("expected KeyError")


def test_size_ranges_are_real_world_metres():
    for cat in catalog.CATEGORIES.values():
        lo, hi = cat.size_range
        assert 0.05 < lo < hi < 0.6, cat.name


def test_docs_catalog_page_is_the_catalog(root):
    page = (root / "docs" / "catalog.md").read_text()
    assert catalog.markdown() in page, "docs/catalog.md is stale: regenerate from `python -m bakgrasp.catalog`"
