"""Registries of named classes that users extend: their own responder models and drone
policies, by :meth:`Registry.register`, by an entry point of the registry's group (found when
a name is not yet known), or by a ``package.module:Class`` reference.

A class loaded by reference is known by that reference (its ``name`` becomes it when it has no
other registered name), so a configuration that names it can be rebuilt in any process that can
import it: a worker on another machine included.
"""

from __future__ import annotations

import contextlib
import importlib
import importlib.metadata
from collections.abc import Iterator, Mapping
from typing import Generic, TypeVar

T = TypeVar("T")


class PluginError(ValueError):
    """A plugin that cannot be used: the message names it, what it lacks and where."""


class Registry(Mapping[str, type[T]], Generic[T]):
    """Classes of one kind by name: ``registry[name]`` (a KeyError for unknown names, as any
    mapping), :meth:`get_class` (a :class:`PluginError` saying what is known), and
    :meth:`register`."""

    def __init__(self, kind: str, base: type[T], group: str,
                 builtins: Mapping[str, type[T]]) -> None:
        self.kind = kind
        self.base = base
        self.group = group
        self._classes: dict[str, type[T]] = dict(builtins)
        self._builtins = frozenset(builtins)

    # -- the mapping: what is registered now ----------------------------------------------
    def __getitem__(self, name: str) -> type[T]:
        return self._classes[name]

    def __iter__(self) -> Iterator[str]:
        return iter(self._classes)

    def __len__(self) -> int:
        return len(self._classes)

    # -- registration -------------------------------------------------------------------------
    def register(self, name: str, cls: type[T], where: str | None = None) -> type[T]:
        """Make ``cls`` known as ``name``; returns it (so it can decorate a class). Names of
        the built-in classes cannot be taken; registering the same class again is allowed."""
        origin = f" ({where})" if where else ""
        if not isinstance(name, str) or not name.strip():
            raise PluginError(f"a {self.kind} needs a non-empty name, got {name!r}{origin}")
        if not (isinstance(cls, type) and issubclass(cls, self.base)):
            raise PluginError(f"{self.kind} {name!r}{origin}: {cls!r} is not a subclass of "
                              f"{self.base.__module__}.{self.base.__qualname__}")
        if getattr(cls, "__abstractmethods__", None):
            missing = ", ".join(sorted(cls.__abstractmethods__))
            raise PluginError(f"{self.kind} {name!r}{origin}: {cls.__qualname__} does not "
                              f"implement {missing}")
        known = self._classes.get(name)
        if known is not None and known is not cls:
            taken = "a built-in" if name in self._builtins else "another"
            raise PluginError(f"{self.kind} {name!r}{origin}: the name is taken by {taken} "
                              f"class, {known.__module__}.{known.__qualname__}")
        if not getattr(cls, "name", ""):
            cls.name = name  # type: ignore[attr-defined]
        self._classes[name] = cls
        return cls

    @contextlib.contextmanager
    def scoped(self) -> Iterator[Registry[T]]:
        """Within the block, registrations (by name, reference or entry point) are made as
        usual; after it the registry holds again exactly what it held before. For tests, and
        for trying a plugin without keeping it."""
        saved = dict(self._classes)
        try:
            yield self
        finally:
            self._classes.clear()
            self._classes.update(saved)

    # -- lookup -------------------------------------------------------------------------------
    def get_class(self, name: str) -> type[T]:
        """The class of ``name``: registered, from an entry point, or a ``module:Class``
        reference (imported and registered under it)."""
        if not isinstance(name, str):
            raise PluginError(f"a {self.kind} is named by a string, got {name!r}")
        if name in self._classes:
            return self._classes[name]
        if ":" in name:
            return self._import(name)
        self._load_entry_points(name)
        if name in self._classes:
            return self._classes[name]
        raise PluginError(f"unknown {self.kind} {name!r}; known: {', '.join(self._classes)}, "
                          "or a 'package.module:Class' reference")

    def _import(self, reference: str) -> type[T]:
        module_name, _, attribute = reference.partition(":")
        if not module_name or not attribute:
            raise PluginError(f"{self.kind} {reference!r}: a reference reads "
                              "'package.module:Class'")
        try:
            module = importlib.import_module(module_name)
        except Exception as exc:
            raise PluginError(f"{self.kind} {reference!r}: cannot import module "
                              f"{module_name!r} ({type(exc).__name__}: {exc})") from None
        obj = module
        for part in attribute.split("."):
            try:
                obj = getattr(obj, part)
            except AttributeError:
                raise PluginError(f"{self.kind} {reference!r}: module {module_name!r} has no "
                                  f"{attribute!r}") from None
        if any(c is obj for c in self._classes.values()):  # known by a name: it stays
            self._classes[reference] = obj
            return obj
        if isinstance(obj, type) and issubclass(obj, self.base) and \
                getattr(obj, "name", "") not in ("", reference):
            obj.name = reference  # type: ignore[attr-defined]  # known by its reference
        return self.register(reference, obj, where=f"imported from {module_name}")

    def _load_entry_points(self, wanted: str) -> None:
        """Register every entry point of the group not yet known (read again at each unknown
        name, so a package installed in a running session is found). One that fails to load
        is an error when it is the one ``wanted``, and passed over otherwise."""
        for entry in importlib.metadata.entry_points(group=self.group):
            if entry.name in self._classes:
                continue
            where = f"entry point {entry.name!r} = {entry.value!r} of group {self.group!r}"
            if entry.dist is not None:
                where += f" in {entry.dist.name}"
            try:
                cls = entry.load()
            except Exception as exc:
                if entry.name != wanted:
                    continue
                raise PluginError(f"{self.kind} {entry.name!r} ({where}): cannot be loaded "
                                  f"({type(exc).__name__}: {exc})") from None
            self.register(entry.name, cls, where=where)
