"""Imports point one way, read from the code itself (every import, at module level or inside a
function): ``evaluation → planners → responders → airsar_marl`` between the packages, and
``policies → learned → pomcp → exact → drone_policy → beliefs → model`` between the planners'
rooms."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from shared_data import REPO

#: the packages, lowest first: a module may import its own package and those below it
PACKAGES = ("airsar_marl", "responders", "planners", "evaluation")
#: the planners' rooms, lowest first (the package's face, planners/__init__.py, hands names on)
PLANNER_ROOMS = ("model", "beliefs", "policy_config", "drone_policy", "exact", "pomcp", "learned",
                 "policies", "fleet")


def module_name(path: Path) -> str:
    parts = list(path.relative_to(REPO).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imported_modules(source: str) -> set[str]:
    """Every module ``source`` imports (a relative import, which the project does not use,
    counts as ``.``, which no rule accepts)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = "." * node.level + (node.module or "")
            out.add(base)
            out |= {f"{base}.{alias.name}" for alias in node.names}
    return out


def rank(module: str) -> tuple[int, int] | None:
    """Where a module stands: its package's place, and for the planners its room's (the
    package's face, which imports every room, ranks above them all)."""
    top = module.split(".")[0]
    if top not in PACKAGES:
        return None
    room = 0
    if top == "planners":
        parts = module.split(".")
        room = PLANNER_ROOMS.index(parts[1]) if len(parts) > 1 and parts[1] in PLANNER_ROOMS \
            else len(PLANNER_ROOMS)
    return PACKAGES.index(top), room


def upward(module: str, imports: set[str]) -> list[str]:
    """The imports of ``module`` that point to a package or planners' room above its own (or
    to the command line, from the rest of evaluation but the command's entry point)."""
    mine = rank(module)
    bad = [name for name in sorted(imports) if name.startswith(".")]
    for name in sorted(imports):
        theirs = rank(name)
        if mine is None or theirs is None:
            continue
        above = theirs[0] > mine[0] or (theirs[0] == mine[0] == PACKAGES.index("planners")
                                        and theirs[1] > mine[1])
        into_cli = name.startswith("evaluation.cli") and \
            not module.startswith(("evaluation.cli", "evaluation.__main__"))  # (the entry)
        if above or into_cli:
            bad.append(name)
    return bad


def test_the_rule_catches_an_upward_import():
    assert upward("responders.base", {"planners.beliefs.base", "airsar_marl"}) == \
        ["planners.beliefs.base"]
    assert upward("planners.beliefs.exact_filter", {"planners.pomcp.config"}) == \
        ["planners.pomcp.config"]
    assert upward("planners.pomcp.planner", {"planners.drone_policy",
                                             "planners.beliefs.base"}) == []
    assert upward("evaluation.results.reports", {"evaluation.cli.options"}) == \
        ["evaluation.cli.options"]
    assert imported_modules("from planners.pomcp import search_kernel as sk\n"
                            "def f():\n    import evaluation.results.store\n") >= \
        {"planners.pomcp", "planners.pomcp.search_kernel", "evaluation.results.store"}
    assert "." in upward("planners.exact.solver", imported_modules("from . import x\n"))
    assert upward("planners.beliefs.base", {"planners"}) == ["planners"]  # the face: all rooms


SOURCES = sorted(p for package in PACKAGES for p in (REPO / package).rglob("*.py"))


@pytest.mark.parametrize("path", SOURCES, ids=lambda p: str(p.relative_to(REPO)))
def test_imports_point_one_way(path):
    module = module_name(path)
    assert upward(module, imported_modules(path.read_text())) == []


def test_every_planner_module_sits_in_a_room():
    loose = [p.name for p in (REPO / "planners").glob("*.py")
             if p.stem not in ("__init__", *PLANNER_ROOMS)]
    rooms = [p.name for p in (REPO / "planners").iterdir()
             if p.is_dir() and p.name != "__pycache__" and p.name not in PLANNER_ROOMS]
    assert loose == [] and rooms == []
