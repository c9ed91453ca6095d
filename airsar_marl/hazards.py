"""Hazards the responders cannot see: a layer of dangerous cells on any scenario.

A hazard is a cell that harms a person on foot who steps into it and that nothing on the
ground tells apart (a weakened floor, a gas pocket, heat behind a door); the drone's sensor
tells it. Each cell holds a hazard with its own prior probability, independently of the others,
drawn afresh each episode from the episode's seed; the prior itself is fixed per scenario and
known to everybody (uniform, in clusters around a few centres, or a map the user gives). No
hazard is ever drawn on the drone's start, a responder's start or a candidate target.

A hazard the drone has sensed is *marked* for everyone at once (the team's tablets show it), as
is one a responder has stepped into. Responders heed marked cells (see
:meth:`airsar_marl.scenario.Scenario.avoiding`).
"""

from __future__ import annotations

import json
import math
import os
import weakref
import zlib
from collections.abc import Hashable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from airsar_marl.tables import bfs_distances

Node = Hashable

#: how the prior is laid over the map: the same everywhere, or highest around a few centres
HAZARD_LAYOUTS = ("uniform", "clusters")
#: no cell's prior exceeds this (a cluster's centre on a small map would otherwise be certain)
MAX_PRIOR = 0.9
#: the mission's cost of one harm, in steps to the survivor (the safety task's objective:
#: steps plus this per harm)
DEFAULT_HARM_COST = 50.0
#: what ``--hazards`` says for no hazards, and for the scenario's default
NO_HAZARDS, DEFAULT_HAZARDS = "none", "default"


def _check_probability(name: str, value: Any, most: float) -> None:
    if isinstance(value, bool) or not isinstance(value, int | float) or \
            not math.isfinite(value) or not 0.0 <= value <= most:
        raise ValueError(f"{name} must be a number in [0, {most:g}], got {value!r}")


def _hashable(node: Any) -> Node:
    """A node read from JSON: a list (a grid cell) becomes a tuple."""
    return tuple(node) if isinstance(node, list) else node


def _jsonable(node: Node) -> Any:
    return list(node) if isinstance(node, tuple) else node


@dataclass(frozen=True)
class Hazards:
    """A scenario's hazard layer: the prior of a hazard in each cell.

    Attributes:
        density: the mean prior over the cells that may hold a hazard.
        layout: ``uniform`` (every such cell ``density``) or ``clusters`` (highest around
            ``clusters`` centres, falling off as exp(-hops / ``radius``), scaled to the
            density's mean; the centres are fixed per scenario, so the prior is known).
        clusters: how many centres a ``clusters`` layout has.
        radius: how far, in hops, a cluster's prior reaches (its fall-off's scale).
        prior_map: the user's own prior, as (node, probability) pairs; it replaces the
            density and the layout (a node left out has none).
    """

    density: float = 0.05
    layout: str = "uniform"
    clusters: int = 3
    radius: int = 3
    prior_map: tuple[tuple[Node, float], ...] = ()

    def __post_init__(self) -> None:
        if self.layout not in HAZARD_LAYOUTS:
            raise ValueError(f"hazards layout={self.layout!r}: must be one of "
                             f"{', '.join(HAZARD_LAYOUTS)}")
        _check_probability("hazards density", self.density, MAX_PRIOR)
        for name, value in (("clusters", self.clusters), ("radius", self.radius)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"hazards {name}={value!r}: must be an integer >= 1")
        pairs = []
        for entry in self.prior_map:
            if not (isinstance(entry, Sequence) and len(entry) == 2):
                raise ValueError(f"hazards prior_map entry {entry!r}: a (node, probability) "
                                 "pair")
            node, p = entry
            _check_probability(f"hazards prior of {node!r}", p, 1.0)
            pairs.append((_hashable(node), float(p)))
        object.__setattr__(self, "prior_map", tuple(pairs))
        object.__setattr__(self, "density", float(self.density))

    def prior(self, scenario) -> np.ndarray:
        """The prior of a hazard in each cell of ``scenario`` (by node index; read-only, and
        built once per scenario)."""
        per_scenario = _PRIORS.setdefault(self, weakref.WeakKeyDictionary())
        found = per_scenario.get(scenario)
        if found is None:
            found = self._build_prior(scenario)
            found.flags.writeable = False
            per_scenario[scenario] = found
        return found

    def _build_prior(self, scenario) -> np.ndarray:
        tb = scenario.tables
        allowed = np.ones(tb.n_nodes, dtype=bool)
        allowed[[tb.index[n] for n in (scenario.drone_start, *scenario.responder_starts)]] = \
            False
        allowed[tb.target_index] = False
        prior = np.zeros(tb.n_nodes)
        if self.prior_map:
            for node, p in self.prior_map:
                i = tb.index.get(node)
                if i is None:
                    raise ValueError(f"hazards prior_map: {node!r} is not a node of scenario "
                                     f"{scenario.name!r}")
                prior[i] = p
        elif self.layout == "uniform":
            prior[:] = self.density
        else:
            prior = self._clustered(scenario, allowed)
        prior[~allowed] = 0.0
        return prior

    def _clustered(self, scenario, allowed: np.ndarray) -> np.ndarray:
        """exp(-hops to the nearest centre / radius), scaled to the density's mean over the
        allowed cells and capped at :data:`MAX_PRIOR`; the centres are drawn from a seed that
        only the scenario's name and size give, so every episode and the drone share them."""
        tb = scenario.tables
        cells = np.flatnonzero(allowed)
        if cells.size == 0:
            return np.zeros(tb.n_nodes)
        key = zlib.crc32(f"{scenario.name}:{tb.n_nodes}:{self.clusters}".encode())
        rng = np.random.default_rng(key)
        centres = rng.choice(cells, size=min(self.clusters, cells.size), replace=False)
        hops = bfs_distances(tb.neighbors, centres).astype(float)
        hops[hops < 0] = np.inf
        shape = np.exp(-hops / self.radius)[cells]
        target = self.density * cells.size
        low, high = 0.0, MAX_PRIOR / max(shape[shape > 0].min(initial=1.0), 1e-300)
        for _ in range(100):  # the scale whose capped prior has the density's mean
            mid = (low + high) / 2
            if np.minimum(shape * mid, MAX_PRIOR).sum() < target:
                low = mid
            else:
                high = mid
        prior = np.zeros(tb.n_nodes)
        prior[cells] = np.minimum(shape * high, MAX_PRIOR)
        return prior

    def draw(self, scenario, rng: np.random.Generator) -> np.ndarray:
        """Where this episode's hazards are: a bool per node index, each cell drawn by its
        prior."""
        return rng.random(scenario.tables.n_nodes) < self.prior(scenario)

    def config(self) -> dict[str, Any]:
        """The layer as an experiment file writes it."""
        if self.prior_map:
            return {"prior_map": [[_jsonable(n), p] for n, p in self.prior_map]}
        out: dict[str, Any] = {"density": self.density, "layout": self.layout}
        if self.layout == "clusters":
            out.update(clusters=self.clusters, radius=self.radius)
        return out

    def label(self) -> str:
        """A short label for tables: ``uniform 0.05``, ``clusters 0.05 x4 r3``, ``map``."""
        if self.prior_map:
            return "map"
        if self.layout == "uniform":
            return f"uniform {self.density:g}"
        return f"clusters {self.density:g} x{self.clusters} r{self.radius}"


#: each layer's prior per scenario
_PRIORS: dict[Hazards, weakref.WeakKeyDictionary] = {}

#: the default layer of each preset, and of every other scenario (map files, your graphs)
PRESET_HAZARDS: dict[str, Hazards] = {
    "small": Hazards(density=0.1),
    "large": Hazards(density=0.05),
    "cross": Hazards(density=0.05),
    "building": Hazards(density=0.05, layout="clusters", clusters=4, radius=3),
    "random64": Hazards(density=0.05, layout="clusters", clusters=6, radius=4),
}
MAP_HAZARDS = Hazards(density=0.03, layout="clusters", clusters=8, radius=6)


def default_hazards(scenario_name: str) -> Hazards:
    """The default hazard layer of a scenario: its preset's, or the maps' one."""
    return PRESET_HAZARDS.get(scenario_name, MAP_HAZARDS)


def parse_hazards(spec: str | Mapping[str, Any] | Hazards | None,
                  scenario_name: str | None = None) -> Hazards | None:
    """A hazard layer from what a command or an experiment file says: ``none``, ``default``
    (the scenario's, :func:`default_hazards`), ``uniform:DENSITY``,
    ``clusters:DENSITY[:COUNT[:RADIUS]]``, a ``.json`` file of ``[node, prior]`` pairs (a grid
    cell's node is ``[row, col]``), or a mapping of :class:`Hazards`' fields."""
    if spec is None or isinstance(spec, Hazards):
        return spec
    if isinstance(spec, Mapping):
        try:
            fields = dict(spec)
            if "prior_map" in fields:
                fields["prior_map"] = tuple(tuple(p) for p in fields["prior_map"])
            return Hazards(**fields)
        except TypeError as exc:
            raise ValueError(f"hazards {dict(spec)!r}: {exc}") from None
    text = str(spec).strip()
    if text.lower() in (NO_HAZARDS, "off", ""):
        return None
    if text.lower() == DEFAULT_HAZARDS:
        if scenario_name is None:
            raise ValueError("hazards 'default' needs the scenario it is the default of")
        return default_hazards(scenario_name)
    if text.lower().endswith(".json"):
        return _read_prior_file(text)
    layout, _, rest = text.partition(":")
    if layout not in HAZARD_LAYOUTS or not rest:
        raise ValueError(f"hazards {text!r}: give none, default, uniform:DENSITY, "
                         "clusters:DENSITY[:COUNT[:RADIUS]] or a .json file of [node, prior] "
                         "pairs")
    parts = rest.split(":")
    if (layout == "uniform" and len(parts) != 1) or len(parts) > 3:
        raise ValueError(f"hazards {text!r}: too many fields for layout {layout}")
    try:
        density = float(parts[0])
        extra = [int(p) for p in parts[1:]]
    except ValueError:
        raise ValueError(f"hazards {text!r}: the density is a number and the count and the "
                         "radius integers") from None
    return Hazards(density, layout, *extra)


def _read_prior_file(path: str) -> Hazards:
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ValueError(f"hazards file {path!r} does not exist") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"hazards file {path!r}: cannot read it ({exc})") from None
    if isinstance(data, Mapping):
        data = list(data.items())
    if not isinstance(data, list):
        raise ValueError(f"hazards file {os.fspath(path)!r}: a list of [node, prior] pairs")
    try:
        return Hazards(prior_map=tuple(tuple(pair) for pair in data))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"hazards file {path!r}: {exc}") from None
