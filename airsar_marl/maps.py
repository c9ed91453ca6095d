"""Map file loaders: the MovingAI benchmark ``.map`` format and a plain ASCII format.

Every problem is a :class:`MapError` naming the file, the line (1-based) and, where it helps,
the column, so a researcher can fix the file without reading our code.

ASCII maps (any suffix but ``.map``) are rows of equal length: ``.`` free, ``#`` or ``@`` wall,
and markers on free cells: ``D`` the drone's start, ``R`` a responder start, ``T`` a candidate
target. Markers become the defaults of a scenario made from the map.
"""

from __future__ import annotations

import os

import networkx as nx
import numpy as np

from airsar_marl.graphs import grid_from_mask

#: MovingAI terrain: passable ``.``, ``G``, ``S`` (swamp); blocked ``@``, ``O``, ``T`` (trees) and
#: ``W`` (water: not passable from land, so no ground agent ever reaches it).
MOVINGAI_PASSABLE = frozenset(".GS")
MOVINGAI_BLOCKED = frozenset("@OTW")
ASCII_FREE = frozenset(".DRT")
ASCII_WALL = frozenset("#@")
ASCII_MARKERS = {"D": "drone", "R": "responder", "T": "target"}
#: Larger maps are refused before any allocation (a bad header must not exhaust memory).
MAX_SIDE = 10_000


class MapError(ValueError):
    """A map file that cannot be used, with where and why."""

    def __init__(self, source: str, line: int | None, problem: str,
                 column: int | None = None) -> None:
        super().__init__(source, line, problem, column)
        self.source, self.line, self.problem, self.column = source, line, problem, column

    def __str__(self) -> str:
        where = self.source
        if self.line is not None:
            where += f":{self.line}"
            if self.column is not None:
                where += f":{self.column}"
        return f"{where}: {self.problem}"


def _rows_of(text: str) -> list[str]:
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    return [line[:-1] if line.endswith("\r") else line for line in lines]


def _header_int(line: str, key: str, source: str, lineno: int) -> int:
    parts = line.split()
    if len(parts) != 2 or parts[0] != key:
        raise MapError(source, lineno, f"bad header: expected '{key} <number>', got {line!r}")
    try:
        value = int(parts[1])
    except ValueError:
        raise MapError(source, lineno,
                       f"bad header: {key} {parts[1]!r} is not an integer") from None
    if not 1 <= value <= MAX_SIDE:
        raise MapError(source, lineno, f"bad header: {key} must be 1..{MAX_SIDE}, got {value}")
    return value


def _check_rows(rows: list[str], width: int, allowed: frozenset[str], source: str,
                first_line: int) -> None:
    for i, row in enumerate(rows):
        if len(row) != width:
            raise MapError(source, first_line + i,
                           f"ragged row: {len(row)} characters where the map is {width} wide")
        bad = set(row) - allowed
        if bad:
            ch = min(bad, key=row.index)
            raise MapError(source, first_line + i,
                           f"unknown character {ch!r} (allowed: {''.join(sorted(allowed))})",
                           column=row.index(ch) + 1)


def _char_grid(rows: list[str]) -> np.ndarray:
    return np.frombuffer("".join(rows).encode("ascii"), dtype="S1").reshape(len(rows), -1)


def parse_movingai(text: str, source: str = "<string>", connectivity: int = 4) -> nx.Graph:
    """Parse a MovingAI ``.map`` (``type``, ``height``, ``width``, ``map`` header, then rows)."""
    lines = _rows_of(text)
    if len(lines) < 4:
        raise MapError(source, len(lines) + 1, "bad header: a MovingAI map starts with 4 lines "
                       "'type ...', 'height H', 'width W', 'map'")
    if not lines[0].startswith("type ") or len(lines[0].split()) != 2:
        raise MapError(source, 1, f"bad header: expected 'type <name>', got {lines[0]!r}")
    height = _header_int(lines[1], "height", source, 2)
    width = _header_int(lines[2], "width", source, 3)
    if lines[3].strip() != "map":
        raise MapError(source, 4, f"bad header: expected 'map', got {lines[3]!r}")
    rows = lines[4:]
    while len(rows) > height and rows[-1].strip() == "":
        rows.pop()
    if len(rows) != height:
        raise MapError(source, 5 + min(len(rows), height),
                       f"the header says height {height} but the map has {len(rows)} rows")
    _check_rows(rows, width, MOVINGAI_PASSABLE | MOVINGAI_BLOCKED, source, 5)
    chars = _char_grid(rows)
    passable = np.isin(chars, [c.encode() for c in MOVINGAI_PASSABLE])
    if not passable.any():
        raise MapError(source, None, "no passable cell")
    return grid_from_mask(passable, connectivity, source=source, first_row_line=5)


def parse_ascii(text: str, source: str = "<string>", connectivity: int = 4) -> nx.Graph:
    """Parse an ASCII map; markers go to ``graph.graph["markers"]`` as lists of nodes."""
    rows = _rows_of(text)
    while rows and rows[-1].strip() == "":
        rows.pop()
    if not rows:
        raise MapError(source, 1, "empty map: no rows")
    width = len(rows[0])
    if width == 0:
        raise MapError(source, 1, "empty first row")
    if len(rows) > MAX_SIDE or width > MAX_SIDE:
        raise MapError(source, None, f"map larger than {MAX_SIDE} cells on a side")
    _check_rows(rows, width, ASCII_FREE | ASCII_WALL, source, 1)
    chars = _char_grid(rows)
    passable = np.isin(chars, [c.encode() for c in ASCII_FREE])
    if not passable.any():
        raise MapError(source, None, "no passable cell")
    graph = grid_from_mask(passable, connectivity, source=source, first_row_line=1)
    graph.graph["markers"] = {
        role: [(int(r), int(c)) for r, c in np.argwhere(chars == ch.encode())]
        for ch, role in ASCII_MARKERS.items()
    }
    return graph


def load_map(path: str | os.PathLike, connectivity: int = 4) -> nx.Graph:
    """Load a map file: MovingAI for ``.map``, the ASCII format otherwise."""
    source = os.fspath(path)
    try:
        with open(source, "rb") as fh:
            raw = fh.read()
    except FileNotFoundError:
        raise MapError(source, None, "no such map file") from None
    except IsADirectoryError:
        raise MapError(source, None, "is a directory, not a map file") from None
    except OSError as exc:
        raise MapError(source, None, f"cannot read the file: {exc.strerror}") from None
    try:
        text = raw.decode("ascii")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise MapError(source, line, f"non-ASCII byte 0x{raw[exc.start]:02x}") from None
    if source.lower().endswith(".map"):
        return parse_movingai(text, source, connectivity)
    return parse_ascii(text, source, connectivity)


def describe_cell(graph: nx.Graph, node: object) -> str:
    """Where a node that is not in the graph would be, in the words of the map file."""
    if graph.graph.get("kind") != "grid" or not (
            isinstance(node, tuple) and len(node) == 2
            and all(isinstance(x, (int, np.integer)) for x in node)):
        return f"{node!r} is not a node of the graph"
    rows, cols = graph.graph["shape"]
    r, c = node
    if not (0 <= r < rows and 0 <= c < cols):
        return f"{node!r} is outside the {rows}x{cols} map"
    first = graph.graph.get("first_row_line")
    where = f" (line {first + r}, column {c + 1} of {graph.graph['source']})" if first else ""
    return f"{node!r} is on a wall{where}"
