"""Where reference counting happens in a compiled numba function: its LLVM IR split into basic
blocks, the blocks that lie on a loop (a cycle of the control-flow graph), and the NRT
incref/decref calls in them."""

from __future__ import annotations

import re
from dataclasses import dataclass, field

_LABEL = re.compile(r"^([A-Za-z0-9_.$\-]+):")
_TARGET = re.compile(r"label %([A-Za-z0-9_.$\-]+)")
_CALLEE = re.compile(r"call [^@]*@([A-Za-z0-9_.$]+)\(")
_DEFINED = re.compile(r"@([^\s(]+)\(")


def _mangled(qualname: str) -> str:
    """``planners.pomcp.search_kernel.search`` as numba mangles it:
    ``8planners5pomcp13search_kernel6search`` (the C++ style numba uses; the CPython wrapper's
    name has ``7cpython`` before it)."""
    return "".join(f"{len(part)}{part}" for part in qualname.split("."))


@dataclass
class Block:
    name: str
    lines: list[str] = field(default_factory=list)
    successors: list[str] = field(default_factory=list)

    @property
    def refcounts(self) -> int:
        return sum(1 for line in self.lines if "@NRT_incref" in line or "@NRT_decref" in line)

    def calls(self) -> set[str]:
        return {m.group(1) for line in self.lines for m in _CALLEE.finditer(line)
                if "@NRT_" not in line}


def function_blocks(ir: str, qualname: str) -> list[Block]:
    """The basic blocks of the compiled function ``qualname`` (e.g.
    ``planners.pomcp.search_kernel.search``) in ``ir``, not of its CPython wrapper."""
    lines = ir.split("\n")
    wanted = "_ZN" + _mangled(qualname)

    def defines(line: str) -> bool:
        name = _DEFINED.search(line) if line.startswith("define ") else None
        return name is not None and name.group(1).startswith(wanted)

    start = next(i for i, line in enumerate(lines) if defines(line))
    blocks: list[Block] = [Block("<entry>")]
    for line in lines[start + 1:]:
        if line.startswith("}"):
            break
        label = _LABEL.match(line)
        if label:
            blocks.append(Block(label.group(1)))
            continue
        blocks[-1].lines.append(line)
        stripped = line.strip()
        branches = stripped.startswith(("br ", "switch ", "indirectbr ", "invoke ", "]"))
        if branches or ("label %" in stripped and not stripped.startswith("%")):
            blocks[-1].successors += _TARGET.findall(stripped)
    if not blocks[0].lines:
        blocks.pop(0)
    return blocks


def loop_blocks(blocks: list[Block]) -> set[str]:
    """Names of the blocks on a cycle of the control-flow graph (Tarjan's strongly connected
    components, iteratively)."""
    graph = {b.name: [s for s in b.successors] for b in blocks}
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    cyclic: set[str] = set()
    counter = 0
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(graph[root]))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            advanced = False
            for child in children:
                if child not in graph:
                    continue
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(graph[child])))
                    advanced = True
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                if len(component) > 1 or node in graph[node]:
                    cyclic.update(component)
    return cyclic


def refcounts_in_loops(blocks: list[Block], allowed_calls: tuple[str, ...]) -> list[str]:
    """Blocks on a loop that increment or decrement a reference count, other than around a
    call to one of ``allowed_calls`` (mangled-name fragments): the block making the call, and
    the blocks that only lead on from it (every predecessor is such a block)."""
    loops = loop_blocks(blocks)
    predecessors: dict[str, set[str]] = {b.name: set() for b in blocks}
    for block in blocks:
        for successor in block.successors:
            predecessors.setdefault(successor, set()).add(block.name)
    around = {b.name for b in blocks
              if any(part in callee for callee in b.calls() for part in allowed_calls)}
    for _ in range(3):  # the call's success branch, then the merge after it
        around |= {name for name, preds in predecessors.items()
                   if preds and preds <= around}
    return [f"{b.name}: {b.refcounts} reference count operation(s)" for b in blocks
            if b.name in loops and b.refcounts and b.name not in around]
