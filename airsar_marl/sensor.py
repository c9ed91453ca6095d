"""The drone's sensor as one value: what it senses from where it stands, and how surely.

Every part of the library that senses, or reasons about sensing (the environment, the
beliefs, the planners, the solver, the reports), takes this one object, so that a new kind
of sensing is a new field here rather than a new argument everywhere.

Two kinds reach differently: ``hops`` senses every node within ``range`` graph hops (on any
graph), ``los`` is a camera: it sees the cells of a grid map within ``range`` cells whose
view is not blocked by a wall (:mod:`airsar_marl.visibility`). A responder in view is seen
with a probability that may fall with its distance; the survivor is *confirmed* within its
own (usually shorter) range, with its own probability: a camera tells a person at 8 m but
confirms a survivor at 2. Hazards are seen as responders are.
"""

from __future__ import annotations

import math
import weakref
from dataclasses import dataclass

import numpy as np

from airsar_marl.tables import GraphTables, bfs_distances
from airsar_marl.visibility import line_of_sight

#: how the sensor reaches: ``hops``, every node within ``range`` graph hops; ``los``, the
#: cells of a grid map within ``range`` cells in line of sight
SENSOR_KINDS = ("hops", "los")

#: how the detection probability falls with distance ``d`` (hops, or cells for ``los``):
#: ``constant`` (``p``), ``linear`` (``p * max(0, 1 - d / scale)``), ``exponential``
#: (``p * exp(-d / scale)``)
FALLOFFS = ("constant", "linear", "exponential")


def parse_falloff(text: str) -> tuple[str, float | None]:
    """A fall-off spec, ``constant``, ``linear:SCALE`` or ``exponential:SCALE``, as the
    sensor's ``(falloff, falloff_scale)``."""
    kind, _, scale = str(text).strip().partition(":")
    if kind not in FALLOFFS:
        raise ValueError(f"falloff {text!r}: must be constant, linear:SCALE or "
                         f"exponential:SCALE (SCALE a distance > 0)")
    if kind == "constant":
        if scale:
            raise ValueError(f"falloff {text!r}: a constant falloff takes no scale")
        return kind, None
    try:
        value = float(scale)
    except ValueError:
        raise ValueError(f"falloff {text!r}: {kind} needs a scale, a distance > 0 "
                         f"({kind}:SCALE)") from None
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"falloff {text!r}: the scale must be a distance > 0")
    return kind, value


def _probability(value: object, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float) or \
            not 0.0 <= float(value) <= 1.0:
        raise ValueError(f"{name} must be a probability in [0, 1], got {value!r}")
    return float(value)


def _reach(value: object, name: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ValueError(f"{name} must be an integer >= 0 (hops, or cells for the los "
                         f"sensor), got {value!r}")
    return value


@dataclass(frozen=True)
class Sensor:
    """The drone's sensor.

    Attributes:
        range: how far it sees responders (and hazards): graph hops for ``hops``, cells
            between centres for ``los`` (0: its own node only).
        detection_prob: the chance that a responder in view at distance 0 is seen, drawn
            each step (1: always).
        kind: how it reaches (:data:`SENSOR_KINDS`).
        falloff: how the chance falls with distance (:data:`FALLOFFS`), for responders and
            the survivor alike.
        falloff_scale: the distance the fall-off is measured in (``linear``: where it reaches
            0; ``exponential``: where it has fallen by a factor e); needed unless constant.
        confirm_range: how far the survivor is confirmed (default: ``range``).
        confirm_prob: the chance that the survivor within ``confirm_range`` at distance 0 is
            confirmed (default: ``detection_prob``).
    """

    range: int = 0
    detection_prob: float = 1.0
    kind: str = "hops"
    falloff: str = "constant"
    falloff_scale: float | None = None
    confirm_range: int | None = None
    confirm_prob: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in SENSOR_KINDS:
            raise ValueError(f"sensor kind={self.kind!r}: must be one of "
                             f"{', '.join(SENSOR_KINDS)}")
        _reach(self.range, "sensor_range (the sensor's range)")
        object.__setattr__(self, "detection_prob",
                           _probability(self.detection_prob, "detection_prob (the sensor's)"))
        if self.falloff not in FALLOFFS:
            raise ValueError(f"sensor falloff={self.falloff!r}: must be one of "
                             f"{', '.join(FALLOFFS)}")
        scale = self.falloff_scale
        if self.falloff == "constant":
            if scale is not None:
                raise ValueError(f"falloff_scale={scale!r} is given, but the falloff is "
                                 f"constant: name the falloff (linear, exponential) too")
        elif isinstance(scale, bool) or not isinstance(scale, int | float) or \
                not math.isfinite(scale) or not scale > 0:
            raise ValueError(f"a {self.falloff} falloff needs falloff_scale, a distance > 0, "
                             f"got {scale!r}")
        else:
            object.__setattr__(self, "falloff_scale", float(scale))
        if self.confirm_range is not None:
            _reach(self.confirm_range, "confirm_range (how far the survivor is confirmed)")
        if self.confirm_prob is not None:
            object.__setattr__(self, "confirm_prob", _probability(
                self.confirm_prob, "confirm_prob (the chance the survivor is confirmed)"))

    @property
    def survivor_range(self) -> int:
        """How far the survivor is confirmed."""
        return self.range if self.confirm_range is None else self.confirm_range

    @property
    def survivor_prob(self) -> float:
        """The chance the survivor is confirmed at distance 0."""
        return self.detection_prob if self.confirm_prob is None else self.confirm_prob

    @property
    def exact(self) -> bool:
        """Whether whatever is in view is always seen, and the survivor always confirmed."""
        return self.detection_prob >= 1.0 and self.survivor_prob >= 1.0 and \
            self.falloff == "constant"

    def chance(self, prob: float, distance: np.ndarray) -> np.ndarray:
        """The detection probability ``prob`` at distance 0 fallen off to ``distance``."""
        distance = np.asarray(distance, dtype=np.float64)
        if self.falloff == "linear":
            return prob * np.maximum(0.0, 1.0 - distance / self.falloff_scale)
        if self.falloff == "exponential":
            return prob * np.exp(-distance / self.falloff_scale)
        return np.full(distance.shape, prob)

    def views(self, tables: GraphTables) -> SensorViews:
        """What the sensor senses from every node of ``tables``, computed once per map."""
        per_sensor = _VIEWS.setdefault(tables, {})
        found = per_sensor.get(self)
        if found is None:
            found = per_sensor[self] = SensorViews.build(self, tables)
        return found

    def reach(self, tables, node: int) -> frozenset[int]:
        """The node indices sensed from node index ``node`` (responders, hazards or the
        survivor) on the scenario's tables."""
        return frozenset(self.views(tables).of(node).tolist())

    def in_range(self, tables, observer: int, seen: int) -> bool:
        """Whether a responder on node index ``seen`` can be seen from ``observer``."""
        return self.views(tables).detection(observer, seen) > 0.0

    def other_fields(self) -> dict[str, object]:
        """The fields besides the range and detection probability that differ from the
        default sensor's (what an experiment's ``sensor:`` holds; empty for a ``hops`` sensor
        of one constant detection probability)."""
        return {name: getattr(self, name) for name in self.__dataclass_fields__
                if name not in ("range", "detection_prob") and
                getattr(self, name) != getattr(DEFAULT_SENSOR, name)}

    def label(self) -> str:
        """A short name of the sensor for experiment and file names: ``los8-d0.9-c2`` is the
        camera of range 8, detection probability 0.9, the survivor confirmed within 2."""
        parts = [f"{self.kind}{self.range}"]
        if self.detection_prob != 1.0:
            parts.append(f"d{self.detection_prob:g}")
        if self.falloff != "constant":
            parts.append(f"{self.falloff}{self.falloff_scale:g}")
        if self.confirm_range is not None:
            parts.append(f"c{self.confirm_range}")
        if self.confirm_prob is not None:
            parts.append(f"cp{self.confirm_prob:g}")
        return "-".join(parts)

    @classmethod
    def of(cls, sensor: Sensor | None = None, **fields: object) -> Sensor:
        """``sensor`` (default: the default sensor) with the fields given instead, where not
        None: the shorthand the environment and the commands take (``range=2`` for the
        range, ``detection_prob=0.8``, ...)."""
        base = sensor or cls()
        given = {name: value for name, value in fields.items() if value is not None}
        unknown = sorted(set(given) - set(cls.__dataclass_fields__))
        if unknown:
            raise ValueError(f"a sensor has no field {unknown[0]!r}; its fields: "
                             f"{', '.join(cls.__dataclass_fields__)}")
        return cls(**{**{name: getattr(base, name) for name in cls.__dataclass_fields__},
                      **given})


@dataclass(frozen=True, eq=False)
class SensorViews:
    """What the sensor senses from every node: ``nodes[start[i]:start[i + 1]]`` (ascending)
    from node ``i``, each with the chance a responder (or hazard) there is seen,
    ``detect``, and the chance the survivor there is confirmed, ``confirm`` (either may be 0
    where the other is not).

    Attributes:
        hops: a bound on the graph hops from a node to any node it senses.
    """

    start: np.ndarray
    nodes: np.ndarray
    detect: np.ndarray
    confirm: np.ndarray
    hops: int

    @classmethod
    def build(cls, sensor: Sensor, tables: GraphTables) -> SensorViews:
        far = max(sensor.range, sensor.survivor_range)
        n = tables.n_nodes
        if sensor.kind == "los":
            sight = line_of_sight(tables, far)
            owner = np.repeat(np.arange(n), np.diff(sight.start))
            order = np.lexsort((sight.seen, owner))
            nodes, distance = sight.seen[order], sight.distance[order]
            start = sight.start
            hops = math.floor(far * math.sqrt(2.0) + 1e-9)
        elif far == 0:
            nodes, distance = np.arange(n, dtype=np.int64), np.zeros(n)
            start = np.arange(n + 1, dtype=np.int64)
            hops = 0
        else:
            rows = [bfs_distances(tables.open_neighbors, i, limit=far) for i in range(n)]
            inside = [np.flatnonzero(d >= 0) for d in rows]
            start = np.zeros(n + 1, dtype=np.int64)
            start[1:] = np.cumsum([len(v) for v in inside])
            nodes = np.concatenate(inside).astype(np.int64)
            distance = np.concatenate([d[v] for d, v in zip(rows, inside, strict=True)]
                                      ).astype(np.float64)
            hops = far
        detect = np.where(distance <= sensor.range + 1e-9,
                          sensor.chance(sensor.detection_prob, distance), 0.0)
        confirm = np.where(distance <= sensor.survivor_range + 1e-9,
                           sensor.chance(sensor.survivor_prob, distance), 0.0)
        keep = (detect > 0.0) | (confirm > 0.0) | (distance == 0.0)
        if not keep.all():  # a fall-off that reaches 0 inside the range
            owner = np.repeat(np.arange(n), np.diff(start))
            start = np.zeros(n + 1, dtype=np.int64)
            start[1:] = np.cumsum(np.bincount(owner[keep], minlength=n))
            nodes, detect, confirm = nodes[keep], detect[keep], confirm[keep]
        arrays = [np.ascontiguousarray(a) for a in
                  (start.astype(np.int64), nodes.astype(np.int64), detect, confirm)]
        for a in arrays:
            a.flags.writeable = False
        return cls(*arrays, hops=hops)

    def of(self, node: int) -> np.ndarray:
        """The node indices sensed from node index ``node``, ascending."""
        return self.nodes[self.start[node]:self.start[node + 1]]

    def _entry(self, observer: int, seen: int) -> int:
        lo, hi = int(self.start[observer]), int(self.start[observer + 1])
        e = lo + int(np.searchsorted(self.nodes[lo:hi], seen))
        return e if e < hi and self.nodes[e] == seen else -1

    def detection(self, observer: int, seen: int) -> float:
        """The chance a responder on ``seen`` is seen from ``observer`` (0: out of view)."""
        e = self._entry(observer, seen)
        return 0.0 if e < 0 else float(self.detect[e])

    def confirmation(self, observer: int, seen: int) -> float:
        """The chance the survivor on ``seen`` is confirmed from ``observer``."""
        e = self._entry(observer, seen)
        return 0.0 if e < 0 else float(self.confirm[e])

    def detection_map(self, observer: int, n_nodes: int, confirm: bool = False) -> np.ndarray:
        """Every node's chance of being seen from ``observer`` (of the survivor being
        confirmed, with ``confirm``), 0 out of view."""
        out = np.zeros(n_nodes)
        lo, hi = self.start[observer], self.start[observer + 1]
        out[self.nodes[lo:hi]] = (self.confirm if confirm else self.detect)[lo:hi]
        return out


_VIEWS: weakref.WeakKeyDictionary[GraphTables, dict[Sensor, SensorViews]] = \
    weakref.WeakKeyDictionary()

#: the default sensor (range 0, always detecting), the one every signature defaults to
DEFAULT_SENSOR = Sensor()
