"""Pictures of an episode: a text map (``ansi``) and an RGB image (``rgb_array``) with an
optional heatmap (e.g. the drone's belief) under the agents.

Grids draw cell by cell; other graphs draw their nodes at ``pos`` (or a seeded layout) with
their edges. Positions are node indices into the scenario's tables.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np

from airsar_marl.graphs import layout_positions
from airsar_marl.scenario import Scenario

WALL = np.array([60, 60, 60], dtype=np.uint8)
FREE = np.array([245, 245, 245], dtype=np.uint8)
HEAT = np.array([220, 40, 40], dtype=np.uint8)
CANDIDATE = np.array([240, 200, 40], dtype=np.uint8)
TARGET = np.array([30, 170, 60], dtype=np.uint8)
DRONE = np.array([30, 90, 220], dtype=np.uint8)
RESPONDER = np.array([240, 120, 20], dtype=np.uint8)
EDGE = np.array([180, 180, 180], dtype=np.uint8)
#: an agent's marker is at least this share of the image's longer side, however small the
#: cells (a 512-pixel image of a map of thousands of cells: 13 pixels)
MARKER_SHARE = 1 / 40


class Renderer:
    """Draws one scenario; the layout of a non-grid graph is computed once."""

    def __init__(self, scenario: Scenario, max_pixels: int = 512) -> None:
        self.scenario = scenario
        self.tables = scenario.tables
        self.max_pixels = max_pixels
        self.candidates = self.tables.target_index
        if scenario.is_grid:
            self.shape = tuple(scenario.graph.graph["shape"])
            self.cells = np.array(self.tables.nodes, dtype=np.int64).reshape(-1, 2)
        else:
            layout = layout_positions(scenario.graph)
            xy = np.array([layout[n] for n in self.tables.nodes], dtype=float)
            xy -= xy.min(axis=0)
            span = max(float(xy.max()), 1e-9)
            side = max(256, min(max_pixels, 24 * int(np.sqrt(self.tables.n_nodes)) + 24))
            self.side = side
            self.points = np.round(6 + xy / span * (side - 13)).astype(np.int64)

    # -- text --------------------------------------------------------------------------------
    def ansi(self, drone: int | Sequence[int], responders: Sequence[int], target: int | None,
             step: int | None = None) -> str:
        """``#`` wall, ``.`` free, ``o`` candidate, ``T`` target, ``D`` a drone (``drone``:
        one node index, or a fleet's), digits responders (``*`` for responder 10 and up); a
        drone hides what it stands on."""
        nodes = self.tables.nodes
        drones = _as_drones(drone)
        header = [] if step is None else [f"step {step}"]
        legend = [f"drone_{k} at {nodes[d]!r}" for k, d in enumerate(drones)] + [
            f"responder_{k} at {nodes[p]!r}" for k, p in enumerate(responders)]
        if target is not None:
            legend.append(f"target at {nodes[target]!r}")
        if not self.scenario.is_grid:
            cand = ", ".join(repr(nodes[i]) for i in self.candidates)
            return "\n".join([*header, *legend, f"candidates: {cand}"]) + "\n"
        rows, cols = self.shape
        grid = np.full((rows, cols), "#", dtype="<U1")
        grid[self.cells[:, 0], self.cells[:, 1]] = "."
        marks: list[tuple[int, str]] = [(int(i), "o") for i in self.candidates]
        if target is not None:
            marks.append((target, "T"))
        marks += [(p, str(k) if k < 10 else "*") for k, p in reversed(list(enumerate(responders)))]
        marks += [(d, "D") for d in reversed(drones)]
        for i, ch in marks:
            r, c = self.cells[i]
            grid[r, c] = ch
        lines = ["".join(row) for row in grid]
        return "\n".join([*header, *lines, "; ".join(legend)]) + "\n"

    # -- image -------------------------------------------------------------------------------
    def rgb(self, drone: int | Sequence[int], responders: Sequence[int], target: int | None,
            heatmap: Mapping | np.ndarray | None = None) -> np.ndarray:
        """An HxWx3 uint8 image; ``heatmap`` maps nodes (or node indices, as an array) to
        non-negative weights, drawn in red scaled to the largest."""
        heat = self._heat_values(heatmap)
        colours = np.repeat(FREE[None, :], self.tables.n_nodes, axis=0).astype(float)
        if heat is not None:
            peak = float(heat.max())
            if peak > 0:
                alpha = (heat / peak)[:, None] * 0.85
                colours = colours * (1 - alpha) + HEAT[None, :] * alpha
        colours = colours.astype(np.uint8)
        # Candidates and the target are framed, not filled, so the heatmap stays visible there.
        frames = [(int(i), CANDIDATE) for i in self.candidates]
        if target is not None:
            frames.append((target, TARGET))
        if self.scenario.is_grid:
            return self._grid_image(colours, frames, drone, responders)
        return self._graph_image(colours, frames, drone, responders)

    def _heat_values(self, heatmap: Mapping | np.ndarray | None) -> np.ndarray | None:
        if heatmap is None:
            return None
        if isinstance(heatmap, Mapping):
            heat = np.zeros(self.tables.n_nodes)
            for node, value in heatmap.items():
                if node not in self.tables.index:
                    raise ValueError(f"heatmap names {node!r}, which is not a node of the map")
                heat[self.tables.index[node]] = float(value)
        else:
            heat = np.asarray(heatmap, dtype=float)
            if heat.shape != (self.tables.n_nodes,):
                raise ValueError(f"a heatmap array needs one value per node "
                                 f"({self.tables.n_nodes}), got shape {heat.shape}")
        if not np.all(np.isfinite(heat)) or np.any(heat < 0):
            raise ValueError("heatmap values must be finite and non-negative")
        return heat

    def _grid_image(self, colours: np.ndarray, frames: list, drone: int | Sequence[int],
                    responders: Sequence[int]) -> np.ndarray:
        rows, cols = self.shape
        cell = int(np.clip(self.max_pixels // max(rows, cols), 2, 24))
        img = np.empty((rows, cols, 3), dtype=np.uint8)
        img[:] = WALL
        img[self.cells[:, 0], self.cells[:, 1]] = colours
        img = np.repeat(np.repeat(img, cell, axis=0), cell, axis=1)
        inset = cell // 5
        inner = cell - 2 * inset
        mark = max(round(max(img.shape[:2]) * MARKER_SHARE), 1)
        if mark > inner:  # cells too small to draw in (a big map): markers over them
            return self._markers(img, cell, mark, frames, drone, responders)
        border = max(1, cell // 8)
        for i, colour in frames:
            r, c = self.cells[i] * cell
            block = img[r:r + cell, c:c + cell]
            block[:border], block[-border:] = colour, colour
            block[:, :border], block[:, -border:] = colour, colour
        for i, colour, slot, sharing in _placed(drone, responders):
            r, c = self.cells[i] * cell
            width = max(inner // sharing, 1)  # agents on one cell side by side, in strips
            left = c + inset + min(slot * width, inner - width)
            img[r + inset:r + cell - inset, left:left + width] = colour
        return img

    def _markers(self, img: np.ndarray, cell: int, mark: int, frames: list,
                 drone: int | Sequence[int],
                 responders: Sequence[int]) -> np.ndarray:
        """Agents as squares ``mark`` pixels wide, outlined, centred on their cells, and
        candidates as rings around theirs: legible wherever the map puts them."""
        half = mark // 2
        ring = max(2, mark // 5)
        for i, colour in frames:  # a ring: four bands around the cell, the map inside kept
            r, c = self.cells[i] * cell + cell // 2
            top, bottom, left, right = r - half - ring, r + half + ring + 1, \
                c - half - ring, c + half + ring + 1
            _fill(img, top, top + ring, left, right, colour)
            _fill(img, bottom - ring, bottom, left, right, colour)
            _fill(img, top, bottom, left, left + ring, colour)
            _fill(img, top, bottom, right - ring, right, colour)
        # the drone first, the responders smaller over it: a responder beside the drone
        # (their markers overlap where cells are small) stays in sight, and so does the drone
        for i, colour, slot, sharing in sorted(_placed(drone, responders),
                                               key=lambda p: p[1] is not DRONE):
            r, c = self.cells[i] * cell + cell // 2
            size = half if colour is DRONE else max(1, (2 * half) // 3)
            width = max((2 * size + 1) // sharing, 2)  # agents on one cell side by side
            left = c - size + slot * width
            _fill(img, r - size - 1, r + size + 2, left - 1, left + width + 1, WALL)
            _fill(img, r - size, r + size + 1, left, left + width, colour)
        return img

    def _graph_image(self, colours: np.ndarray, frames: list, drone: int | Sequence[int],
                     responders: Sequence[int]) -> np.ndarray:
        side = self.side
        img = np.full((side, side, 3), 255, dtype=np.uint8)
        pts = self.points
        neighbors = self.tables.neighbors
        for i in range(self.tables.n_nodes):
            for j in neighbors[i]:
                if j > i:
                    steps = int(np.abs(pts[j] - pts[i]).max()) + 1
                    line = np.round(np.linspace(pts[i], pts[j], steps)).astype(np.int64)
                    img[line[:, 0], line[:, 1]] = EDGE
        for i, colour in frames:
            r, c = pts[i]
            img[r - 3:r + 4, c - 3:c + 4] = colour
        for i in range(self.tables.n_nodes):
            r, c = pts[i]
            img[r - 2:r + 3, c - 2:c + 3] = colours[i]
        for i, colour, slot, sharing in _placed(drone, responders):
            r, c = pts[i]
            if sharing == 1:
                img[r - 4:r + 5, c - 4:c + 5] = colour
            else:  # side by side, smaller, centred on the node
                left = c - 3 * sharing + 6 * slot
                img[max(r - 3, 0):r + 4, max(left, 0):left + 5] = colour
        return img


def _fill(img: np.ndarray, r0: int, r1: int, c0: int, c1: int, colour: np.ndarray) -> None:
    """Paint rows ``r0:r1`` and columns ``c0:c1`` of ``img`` (clipped to it) ``colour``."""
    rows, cols = img.shape[:2]
    img[max(r0, 0):min(r1, rows), max(c0, 0):min(c1, cols)] = colour


def _as_drones(drone: int | Sequence[int]) -> tuple[int, ...]:
    """One drone's node index, or a fleet's, as the fleet's."""
    return (int(drone),) if np.ndim(drone) == 0 else tuple(int(d) for d in drone)


def _placed(drone: int | Sequence[int], responders: Sequence[int]
            ) -> list[tuple[int, np.ndarray, int, int]]:
    """Every agent to draw as (node index, colour, its place among the agents on that node,
    how many share it): agents on one node are drawn side by side, none hidden."""
    agents = [*((int(p), RESPONDER) for p in responders),
              *((d, DRONE) for d in _as_drones(drone))]
    count: dict[int, int] = {}
    for node, _ in agents:
        count[node] = count.get(node, 0) + 1
    seen: dict[int, int] = {}
    placed = []
    for node, colour in agents:
        slot = seen.get(node, 0)
        seen[node] = slot + 1
        placed.append((node, colour, slot, count[node]))
    return placed
