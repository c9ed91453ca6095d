"""Where a compiled kernel reads a tuple by position: ``problem[3]``, ``a, b = steps``,
``f(*graph)``, ``for x in model``. The model and the kernels' other named tuples are to be
read by field name, so that adding a field changes no reader.

Which parameters hold tuples is found three ways: the types numba compiled a kernel for
(its signatures), the fields read from a parameter (``model.world`` makes ``model`` a named
tuple), and the calls between kernels (a tuple handed on stays one); then every read of such a
parameter, or of a tuple field of it, is checked.
"""

from __future__ import annotations

import ast
import inspect
import textwrap
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field

from numba.core import types


@dataclass
class Kernel:
    name: str
    node: ast.FunctionDef
    params: list[str]
    module: str
    tuples: set[str] = field(default_factory=set)


def _is_njit(decorator: ast.expr) -> bool:
    target = decorator.func if isinstance(decorator, ast.Call) else decorator
    return (isinstance(target, ast.Name) and target.id == "njit") or \
        (isinstance(target, ast.Attribute) and target.attr == "njit")


def kernels_of(source: str, module: str) -> dict[str, Kernel]:
    """The njit-decorated functions of a module's source, by name."""
    tree = ast.parse(textwrap.dedent(source))
    out = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef) and any(_is_njit(d) for d in node.decorator_list):
            out[node.name] = Kernel(node.name, node, [a.arg for a in node.args.args], module)
    return out


def tuple_fields(classes: Iterable[type]) -> tuple[set[str], set[str]]:
    """The field names of named-tuple classes, and those of their fields that are named
    tuples themselves (by annotation)."""
    classes = list(classes)
    names = {c.__name__ for c in classes}
    every, nested = set(), set()
    for cls in classes:
        for name, annotation in getattr(cls, "__annotations__", {}).items():
            every.add(name)
            if str(annotation) in names:
                nested.add(name)
    return every, nested


def _root(node: ast.expr) -> str | None:
    while isinstance(node, ast.Attribute):
        node = node.value
    return node.id if isinstance(node, ast.Name) else None


def _tuple_valued(node: ast.expr, tuples: set[str], nested: set[str]) -> bool:
    """Whether an expression is one of the tuples: a tuple name, or a tuple field of one."""
    if isinstance(node, ast.Name):
        return node.id in tuples
    return isinstance(node, ast.Attribute) and node.attr in nested and \
        _tuple_valued(node.value, tuples, nested)


def _aliases(kernel: Kernel, nested: set[str]) -> None:
    """Names bound to a tuple or a tuple field of one (``world = model.world``) join it."""
    changed = True
    while changed:
        changed = False
        for node in ast.walk(kernel.node):
            if not isinstance(node, ast.Assign):
                continue
            pairs = []
            for target in node.targets:
                if isinstance(target, ast.Tuple) and isinstance(node.value, ast.Tuple):
                    pairs += zip(target.elts, node.value.elts, strict=False)
                else:
                    pairs.append((target, node.value))
            for target, value in pairs:
                if isinstance(target, ast.Name) and target.id not in kernel.tuples and \
                        _tuple_valued(value, kernel.tuples, nested):
                    kernel.tuples.add(target.id)
                    changed = True


def find_tuple_params(kernels: Mapping[str, Kernel], compiled: Mapping[str, object],
                      fields: set[str], nested: set[str],
                      resolve: Callable[[Kernel, str], str | None] | None = None) -> None:
    """Mark each kernel's parameters that hold tuples (see the module's docstring).
    ``kernels`` and ``compiled`` (the dispatchers) share keys; ``resolve`` gives the key of
    the kernel a name called in a kernel is (default: the name itself)."""
    resolve = resolve or (lambda kernel, name: name)
    for name, kernel in kernels.items():
        dispatcher = compiled.get(name)
        for signature in getattr(dispatcher, "signatures", ()):
            for param, argtype in zip(kernel.params, signature, strict=False):
                if isinstance(argtype, types.BaseTuple):
                    kernel.tuples.add(param)
        for node in ast.walk(kernel.node):
            if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and \
                    node.value.id in kernel.params and node.attr in fields:
                kernel.tuples.add(node.value.id)
    changed = True
    while changed:
        changed = False
        for kernel in kernels.values():
            _aliases(kernel, nested)
            for node in ast.walk(kernel.node):
                if not (isinstance(node, ast.Call) and isinstance(node.func, ast.Name)):
                    continue
                callee = kernels.get(resolve(kernel, node.func.id))
                if callee is None:
                    continue
                for param, arg in zip(callee.params, node.args, strict=False):
                    if _tuple_valued(arg, kernel.tuples, nested) and param not in callee.tuples:
                        callee.tuples.add(param)
                        changed = True


def positional_reads(kernel: Kernel, nested: set[str]) -> list[str]:
    """Every read of one of the kernel's tuples by position: ``line: code``."""
    found = []

    def flag(node: ast.AST) -> None:
        found.append(f"{kernel.module}.{kernel.name}, line {node.lineno}: "
                     f"{ast.unparse(node)}")

    def is_tuple(node: ast.expr) -> bool:
        return _tuple_valued(node, kernel.tuples, nested)

    for node in ast.walk(kernel.node):
        if isinstance(node, ast.Subscript | ast.Starred) and is_tuple(node.value):
            flag(node)  # problem[3], f(*graph)
        elif isinstance(node, ast.Assign) and is_tuple(node.value) and \
                any(isinstance(target, ast.Tuple) for target in node.targets):
            flag(node)  # a, b = steps
        elif isinstance(node, ast.For) and is_tuple(node.iter):
            flag(node.iter)  # for x in model
    return found


def package_kernels(modules) -> tuple[dict[str, Kernel], dict[str, object],
                                      Callable[[Kernel, str], str | None]]:
    """The kernels of several modules keyed ``module.name``, their dispatchers, and the
    resolver of a called name through the caller's module (its imports included)."""
    kernels, compiled, spaces = {}, {}, {}
    for module in modules:
        spaces[module.__name__] = vars(module)
        for name, kernel in kernels_of(inspect.getsource(module), module.__name__).items():
            kernels[f"{module.__name__}.{name}"] = kernel
            compiled[f"{module.__name__}.{name}"] = getattr(module, name)

    def resolve(kernel: Kernel, name: str) -> str | None:
        target = spaces[kernel.module].get(name)
        py_func = getattr(target, "py_func", None)
        return None if py_func is None else f"{py_func.__module__}.{py_func.__name__}"

    return kernels, compiled, resolve
