"""The memory of the compiled bound search's belief graph: its arrays (laid out as
:mod:`planners.exact.search.graph_kernels` reads them), each in anonymous memory of its own, grown
when a kernel reports it full.

Where the platform remaps memory (Linux's ``mremap``, behind :meth:`mmap.mmap.resize`) an
array grows in place: its pages move to the larger mapping without being copied or touched,
so growing costs no copy and no second array at its peak, and the search can fill its memory
budget. Elsewhere it is copied into a larger mapping, and the budget counts both while that
happens. Anonymous mappings also keep numpy's allocator out: numpy asks for transparent huge
pages from 4 MB on, and on a virtual machine zeroing them took 1.5 s of system time in a
4-connected ``small`` search of 6 s (0.3 s without).
"""

from __future__ import annotations

import mmap
import sys
from typing import NamedTuple

import numpy as np

from planners.exact.search import graph_kernels as gk

#: how much a full array of the graph grows: the first factor that fits the memory budget
GROWTH_FACTORS = (2.0, 1.5, 1.25, 1.125, 1.0625)
#: whether an array grows in place (its mapping remapped) rather than by a copy
GROWS_IN_PLACE = sys.platform.startswith("linux")

#: the arrays each kernel status names as full
GROWN = {gk.NODES_FULL: ("node_int", "node_real", "node_w", "node_off"),
         gk.STATES_FULL: ("state_code", "state_prob"),
         gk.ACTIONS_FULL: ("act_int", "act_real"),
         gk.OUTCOMES_FULL: ("out_child", "out_real")}
_FLAGS = {"flags": mmap.MAP_PRIVATE | mmap.MAP_ANONYMOUS} if hasattr(mmap, "MAP_PRIVATE") \
    else {}


def _mapping(nbytes: int) -> mmap.mmap:
    """Zeroed anonymous memory of ``nbytes`` (at least one byte: a mapping cannot be empty)."""
    return mmap.mmap(-1, max(nbytes, 1), **_FLAGS)


def _view(memory: mmap.mmap, shape: tuple[int, ...], dtype: np.dtype) -> np.ndarray:
    count = int(np.prod(shape))
    return np.frombuffer(memory, dtype=dtype, count=count).reshape(shape)


class SearchGraph(NamedTuple):
    """The graph's arrays as the kernels read them, by field name (their columns:
    :mod:`planners.exact.search.graph_kernels`)."""

    node_int: np.ndarray
    node_real: np.ndarray
    node_w: np.ndarray
    node_off: np.ndarray
    state_code: np.ndarray
    state_prob: np.ndarray
    act_int: np.ndarray
    act_real: np.ndarray
    out_child: np.ndarray
    out_real: np.ndarray
    table: np.ndarray
    counts: np.ndarray


class GraphArrays:
    """The graph's arrays (:class:`SearchGraph`'s fields, read as attributes), grown by
    doubling, and by less near the memory budget. Each is the only view of its mapping
    (``memory``), so that the mapping can be resized under it: hold none of them across a
    growth."""

    def __init__(self, arrays: dict[str, np.ndarray], memory: dict[str, mmap.mmap]) -> None:
        self.arrays = arrays
        self.memory = memory

    def __getattr__(self, name: str) -> np.ndarray:
        try:
            return self.__dict__["arrays"][name]
        except KeyError:
            raise AttributeError(name) from None

    @classmethod
    def empty(cls, n_targets: int, n_responders: int, n_actions: int,
              nodes: int = 1 << 12) -> GraphArrays:
        shapes = {"node_int": ((nodes, gk.SEG + n_responders), np.int64),
                  "node_real": ((nodes, gk.MOVE_LOWER + n_actions), np.float64),
                  "node_w": ((nodes, n_targets), np.float64),
                  "node_off": ((nodes, n_responders, n_targets + 1), np.int64),
                  "state_code": ((nodes * 16,), np.int64),
                  "state_prob": ((nodes * 16,), np.float64),
                  "act_int": ((nodes * 4, 3), np.int64), "act_real": ((nodes * 4, 3), np.float64),
                  "out_child": ((nodes * 8,), np.int64),
                  "out_real": ((nodes * 8, 4), np.float64),
                  "table": ((cls._table_size(nodes),), np.int64)}
        memory = {name: _mapping(int(np.prod(shape)) * np.dtype(dtype).itemsize)
                  for name, (shape, dtype) in shapes.items()}
        arrays = {name: _view(memory[name], shape, np.dtype(dtype))
                  for name, (shape, dtype) in shapes.items()}
        return cls({**arrays, "counts": np.zeros(4, dtype=np.int64)}, memory)

    def as_tuple(self) -> SearchGraph:
        """The arrays as the kernels read them (made anew: hold none across a growth)."""
        return SearchGraph(**self.arrays)

    def nbytes(self) -> int:
        return sum(a.nbytes for a in self.as_tuple())

    def _new_rows(self, status: int, name: str, max_nodes: int, factor: float = 2.0) -> int:
        old = getattr(self, name).shape[0]
        rows = max(int(old * factor), old + 1)
        return min(rows, max_nodes) if status == gk.NODES_FULL else rows

    @staticmethod
    def _table_size(nodes: int) -> int:
        """The hash table for ``nodes`` nodes: a power of two at least four times as many."""
        return 1 << int(np.ceil(np.log2(4 * nodes)))

    def nbytes_after_growth(self, status: int, max_nodes: int, factor: float = 2.0) -> int:
        """What :meth:`grow` with ``factor`` would make the arrays hold, in bytes."""
        total = self.nbytes()
        for name in GROWN[status]:
            old = getattr(self, name)
            total += (self._new_rows(status, name, max_nodes, factor) - old.shape[0]) * \
                old[:1].nbytes
        if status == gk.NODES_FULL:
            total += 8 * self._table_size(
                self._new_rows(status, "node_int", max_nodes, factor)) - self.table.nbytes
        return total

    def peak_nbytes_of_growth(self, status: int, max_nodes: int, factor: float = 2.0) -> int:
        """The most the arrays hold while :meth:`grow` runs: all of them grown, plus, where
        an array is copied rather than grown in place, the old copy of the largest it
        replaces (each array is copied into its new one in turn)."""
        after = self.nbytes_after_growth(status, max_nodes, factor)
        if GROWS_IN_PLACE:
            return after
        replaced = [getattr(self, name).nbytes for name in GROWN[status]]
        if status == gk.NODES_FULL:
            replaced.append(self.table.nbytes)
        return after + max(replaced)

    def growth_within(self, status: int, max_nodes: int, max_bytes: int) -> float | None:
        """The largest of :data:`GROWTH_FACTORS` whose growth stays within ``max_bytes`` at
        its peak (None: not even the least): doubling while there is room, then what fits, so
        a search uses its memory budget instead of stopping up to half short of it."""
        for factor in GROWTH_FACTORS:
            if self.peak_nbytes_of_growth(status, max_nodes, factor) <= max_bytes:
                return factor
        return None

    def grow(self, status: int, max_nodes: int, factor: float = 2.0) -> None:
        """Grow the arrays the status names as full ``factor``-fold, nodes to at most
        ``max_nodes`` (the hash table with them, a power of two at least four times their
        number, refilled). Raises :class:`MemoryError`, every array as it was, when the
        machine refuses the memory: grown alone, an array would let the kernels write past
        the end of its neighbours."""
        rows = {name: self._new_rows(status, name, max_nodes, factor)
                for name in GROWN[status]}
        if status == gk.NODES_FULL:
            rows["table"] = self._table_size(rows["node_int"])
        held = {name: getattr(self, name).shape[0] for name in rows}
        try:
            for name in rows:
                self._set_rows(name, rows[name])
        except (OSError, MemoryError) as exc:
            for name in rows:
                self._set_rows(name, held[name])
            wanted = self.nbytes_after_growth(status, max_nodes, factor) / 2 ** 30
            raise MemoryError(f"the machine refused the {wanted:.3g} GiB the belief graph "
                              f"grew to") from exc
        if status == gk.NODES_FULL:
            gk.rehash(self.as_tuple())  # (which clears the table first)

    def _set_rows(self, name: str, rows: int) -> None:
        """Array ``name`` with ``rows`` rows, the rows it held kept (new memory is zero), its
        mapping enlarged if it is too small; unchanged if that fails."""
        old = self.arrays[name]
        shape, dtype = old.shape, old.dtype
        self.arrays[name] = None
        del old  # the mapping's only view: it can now be resized under it
        try:
            nbytes = rows * int(np.prod(shape[1:])) * dtype.itemsize
            if nbytes > len(self.memory[name]):  # (back to fewer rows never asks for memory)
                _enlarge(self.memory, name, nbytes)
            shape = (rows, *shape[1:])
        finally:
            self.arrays[name] = _view(self.memory[name], shape, dtype)


def _enlarge(memory: dict[str, mmap.mmap], name: str, nbytes: int) -> None:
    """Mapping ``name`` of ``memory`` enlarged to ``nbytes``: remapped where the platform can
    (:data:`GROWS_IN_PLACE`), else copied into a new one."""
    old = memory[name]
    if GROWS_IN_PLACE:
        old.resize(nbytes)
        return
    larger = _mapping(nbytes)
    np.frombuffer(larger, np.uint8, count=len(old))[:] = np.frombuffer(old, np.uint8)
    memory[name] = larger  # the old mapping is freed with its last view
