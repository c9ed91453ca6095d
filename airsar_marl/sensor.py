"""The drone's sensor as one value: what it senses from where it stands, and how surely.

Every part of the library that senses, or reasons about sensing (the environment, the
beliefs, the planners, the solver, the reports), takes this one object, so that a new kind
of sensing is a new field here rather than a new argument everywhere.
"""

from __future__ import annotations

from dataclasses import dataclass

#: how the sensor reaches: ``hops``, every node within ``range`` graph hops
SENSOR_KINDS = ("hops",)


@dataclass(frozen=True)
class Sensor:
    """The drone's sensor.

    Attributes:
        range: how far it senses, in graph hops (0: its own node only).
        detection_prob: the chance that a responder or the target in range is seen, drawn
            each step (1: always).
        kind: how it reaches (:data:`SENSOR_KINDS`).
    """

    range: int = 0
    detection_prob: float = 1.0
    kind: str = "hops"

    def __post_init__(self) -> None:
        if self.kind not in SENSOR_KINDS:
            raise ValueError(f"sensor kind={self.kind!r}: must be one of "
                             f"{', '.join(SENSOR_KINDS)}")
        if isinstance(self.range, bool) or not isinstance(self.range, int) or self.range < 0:
            raise ValueError(f"sensor_range (the sensor's range) must be an integer >= 0 "
                             f"(hops), got {self.range!r}")
        p = self.detection_prob
        if isinstance(p, bool) or not isinstance(p, int | float) or not 0.0 <= float(p) <= 1.0:
            raise ValueError(f"detection_prob (the sensor's) must be a probability in [0, 1], "
                             f"got {p!r}")
        object.__setattr__(self, "detection_prob", float(p))

    @property
    def exact(self) -> bool:
        """Whether what is in range is always seen."""
        return self.detection_prob >= 1.0

    def reach(self, tables, node: int) -> frozenset[int]:
        """The node indices sensed from node index ``node`` on the scenario's tables."""
        return tables.ball(node, self.range)

    def in_range(self, tables, observer: int, seen: int) -> bool:
        return tables.within(observer, seen, self.range)

    @classmethod
    def of(cls, sensor: Sensor | None = None, *, range: int | None = None,
           detection_prob: float | None = None) -> Sensor:
        """``sensor`` (default: the default sensor) with the range or detection probability
        given instead, where given: the shorthand the environment and the commands take."""
        base = sensor or cls()
        return cls(range=base.range if range is None else range,
                   detection_prob=base.detection_prob if detection_prob is None
                   else detection_prob, kind=base.kind)


#: the default sensor (range 0, always detecting), the one every signature defaults to
DEFAULT_SENSOR = Sensor()
