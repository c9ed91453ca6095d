"""The public API holds still: every name the documentation imports imports, every policy,
belief and responder model class is importable from its package's top, and the module paths
of earlier releases still import (each with one warning naming where it lives now)."""

from __future__ import annotations

import ast
import importlib
import re
import subprocess
import sys

import pytest

from shared_data import REPO

#: what the docs' and the README's code blocks import, and what their API pages render
DOC_FILES = sorted([REPO / "README.md", *(REPO / "docs").rglob("*.md")])


def _documented_imports() -> set[tuple[str, str | None]]:
    """(module, name) for every ``from module import name`` and (module, None) for every
    ``import module`` and ``::: module`` in the docs."""
    found: set[tuple[str, str | None]] = set()
    for path in DOC_FILES:
        text = path.read_text()
        found |= {(m, None) for m in re.findall(r"^::: ([\w.]+)", text, flags=re.M)}
        for block in re.findall(r"```python\n(.*?)```", text, flags=re.S):
            for node in ast.walk(ast.parse(block)):
                if isinstance(node, ast.ImportFrom) and node.module:
                    found |= {(node.module, alias.name) for alias in node.names}
                elif isinstance(node, ast.Import):
                    found |= {(alias.name, None) for alias in node.names}
    return {(m, n) for m, n in found
            if m.split(".")[0] in ("airsar_marl", "responders", "planners", "evaluation")}


def test_the_docs_import_something():
    modules = {m for m, _ in _documented_imports()}
    assert {"planners", "airsar_marl", "evaluation.running.episode"} <= modules


@pytest.mark.parametrize(("module", "name"), sorted(_documented_imports(),
                                                    key=lambda p: (p[0], p[1] or "")))
def test_every_name_the_docs_import_imports(module, name):
    loaded = importlib.import_module(module)
    if name is not None:
        assert hasattr(loaded, name), f"the docs import {name} from {module}"


def test_every_policy_belief_and_model_class_is_importable_from_its_package_s_top():
    import planners
    import responders
    from planners.beliefs.registry import BELIEFS
    from planners.policies.registry import POLICIES
    from responders.registry import MODELS

    for name in POLICIES:
        cls = POLICIES.get_class(name)
        assert getattr(planners, cls.__name__, None) is cls, f"planners.{cls.__name__}"
    for cls in BELIEFS.values():
        assert getattr(planners, cls.__name__, None) is cls, f"planners.{cls.__name__}"
    for name in MODELS:
        cls = MODELS.get_class(name)
        assert getattr(responders, cls.__name__, None) is cls, f"responders.{cls.__name__}"
    for cls in (planners.Sweep, planners.GreedyNearest, planners.FollowResponder,
                planners.Oracle, planners.Informed):
        assert cls.__module__ == "planners.policies.baselines"


@pytest.mark.parametrize("package", ["responders", "planners", "evaluation"])
def test_the_paths_of_earlier_releases_import_with_one_warning_each(package):
    """In a fresh interpreter, as a user's plugin would: each old path gives the very objects
    of the modules it moved to, and warns once, naming them."""
    MOVED_MODULES = importlib.import_module(package).MOVED_MODULES

    code = f"""
import importlib, warnings
warnings.simplefilter("always")
from airsar_marl.moved_modules import MovedModuleWarning
moved = {dict(MOVED_MODULES)!r}
for old, targets in moved.items():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        alias = importlib.import_module(old)
        importlib.import_module(old)  # a second import is the first's module: no warning
    said = [w for w in caught if issubclass(w.category, MovedModuleWarning)]
    assert len(said) == 1 and all(t in str(said[0].message) for t in targets), (old, said)
    for target in targets:
        new = importlib.import_module(target)
        for name in getattr(new, "__all__", None) or [n for n in vars(new) if n[0] != "_"]:
            assert getattr(alias, name) is getattr(new, name), (old, name)
from planners.baselines import Sweep
from planners.policies.baselines import Sweep as Now
class MySweep(Sweep):  # a plugin written against the old path
    name = "my_sweep"
assert issubclass(MySweep, Now)
print("ok", len(moved))
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          cwd=REPO)
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["ok", str(len(MOVED_MODULES))]


def test_names_a_package_gave_in_earlier_releases_still_import_with_a_warning():
    """``responders.DroneGymEnv`` (the drone's Gymnasium environment, now beside the other
    wrappers in ``planners.learned``) is the very class, with a warning naming where it
    lives."""
    import warnings

    import responders
    from airsar_marl.moved_modules import MovedModuleWarning

    for name, where in responders.MOVED_NAMES.items():
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            old = getattr(responders, name)
        assert old is getattr(importlib.import_module(where), name)
        assert any(issubclass(w.category, MovedModuleWarning) and where in str(w.message)
                   for w in caught)
    with pytest.raises(AttributeError, match="no attribute 'Nothing'"):
        responders.Nothing  # noqa: B018
