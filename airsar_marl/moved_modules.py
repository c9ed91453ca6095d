"""Module paths of earlier releases, kept as aliases: ``import planners.baselines`` (where the
baselines lived before ``planners`` was grouped into rooms) still gives the baselines, with a
warning, once, that names where they live now. A package registers its moved modules with
:func:`alias_moved_modules`; an alias is a module of its own whose names are the new modules'
very objects (the same classes, so ``isinstance`` and subclassing work as before)."""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import types
import warnings
from collections.abc import Mapping, Sequence


class MovedModuleWarning(FutureWarning):
    """A module was imported by the path of an earlier release."""


class _MovedModules(importlib.abc.MetaPathFinder, importlib.abc.Loader):
    """Finds the old paths registered, and loads each as its new modules' names."""

    def __init__(self) -> None:
        self.moved: dict[str, tuple[str, ...]] = {}

    def find_spec(self, fullname: str, path: Sequence[str] | None = None,
                  target: types.ModuleType | None = None
                  ) -> importlib.machinery.ModuleSpec | None:
        if fullname not in self.moved:
            return None
        return importlib.machinery.ModuleSpec(fullname, self)

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> types.ModuleType | None:
        return None  # the default: a new, empty module

    def exec_module(self, module: types.ModuleType) -> None:
        targets = self.moved[module.__name__]
        warnings.warn(f"{module.__name__} is the path of an earlier release: import from "
                      f"{' and '.join(targets)} (or the package's top, "
                      f"{module.__name__.split('.')[0]}), which this alias gives",
                      MovedModuleWarning, stacklevel=2)
        for target in targets:
            new = importlib.import_module(target)
            names = getattr(new, "__all__", None) or \
                [name for name in vars(new) if not name.startswith("_")]
            for name in names:
                setattr(module, name, getattr(new, name))
        module.__doc__ = f"An alias of {', '.join(targets)} (a path of an earlier release)."
        if any(old.startswith(module.__name__ + ".") for old in self.moved):
            module.__path__ = []  # an old package: its old submodules import through it too


_FINDER = _MovedModules()


def alias_moved_modules(moved: Mapping[str, Sequence[str]]) -> None:
    """Make each old module path of ``moved`` importable as the module(s) it maps to."""
    _FINDER.moved.update({old: tuple(new) for old, new in moved.items()})
    if _FINDER not in sys.meta_path:
        sys.meta_path.append(_FINDER)
