"""What the page may send, checked before anything acts on it.

Every message from the page is one JSON object with a ``type``. Anything else (not JSON, too
long, an unknown type, a missing or mistyped field, an id with characters outside the allowed
set) is refused with a :class:`Refused` that says what is wrong; nothing the page sends ever
names a file.

Messages:

- ``{"type": "start", "participant": "P01"}``: begin an episode (the participant may be left
  out when the server was started with one);
- ``{"type": "move", "step": 3, "action": "N"}`` or ``{"type": "move", "step": 3, "node": 17}``:
  the person's move for step 3, by action name or by the index of a neighbouring node;
- ``{"type": "quit"}``: leave the episode (it is stored as abandoned).
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass

#: Where ``airsar play`` listens unless told otherwise: only this machine.
DEFAULT_HOST = "127.0.0.1"
#: The port it listens on unless told otherwise.
DEFAULT_PORT = 8765
#: Longest message accepted (characters).
MAX_MESSAGE = 1024
#: Participant ids and condition names: a letter or digit, then letters, digits, ``_.-``.
ID_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.-]{0,63}")


class Refused(ValueError):
    """A message the server does not act on; the text says why and goes back to the page."""


@dataclass(frozen=True)
class Start:
    participant: str | None


@dataclass(frozen=True)
class Move:
    step: int
    action: str | None = None
    node: int | None = None


@dataclass(frozen=True)
class Quit:
    pass


Message = Start | Move | Quit
_FIELDS = {"start": {"type", "participant"}, "move": {"type", "step", "action", "node"},
           "quit": {"type"}}


def check_id(value: object, what: str = "participant id") -> str:
    """``value`` as an id (surrounding blanks dropped), or :class:`Refused`."""
    if not isinstance(value, str):
        raise Refused(f"{what} must be text, got {type(value).__name__}")
    text = value.strip()
    if not ID_PATTERN.fullmatch(text):
        raise Refused(f"{what} {text[:70]!r} is not allowed: use 1-64 letters, digits, '_', "
                      "'.' or '-', starting with a letter or digit")
    return text


def parse_message(text: object) -> Message:
    """One message from the page, validated; :class:`Refused` otherwise."""
    if not isinstance(text, str):
        raise Refused("messages must be JSON text")
    if len(text) > MAX_MESSAGE:
        raise Refused(f"message too long ({len(text)} characters; at most {MAX_MESSAGE})")
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise Refused(f"not JSON: {exc.msg} at character {exc.pos}") from None
    if not isinstance(data, dict):
        raise Refused("a message must be a JSON object with a 'type'")
    kind = data.get("type")
    if not isinstance(kind, str) or kind not in _FIELDS:  # a list or object is no type name
        raise Refused(f"unknown message type {kind!r}; allowed: {', '.join(_FIELDS)}")
    unknown = sorted(set(data) - _FIELDS[kind])
    if unknown:
        raise Refused(f"{kind}: unknown field(s) {', '.join(map(repr, unknown))}; allowed: "
                      f"{', '.join(sorted(_FIELDS[kind]))}")
    if kind == "start":
        participant = data.get("participant")
        blank = participant is None or (isinstance(participant, str) and not participant.strip())
        return Start(None if blank else check_id(participant))
    if kind == "quit":
        return Quit()
    step = data.get("step")
    if isinstance(step, bool) or not isinstance(step, int) or step < 0:
        raise Refused(f"move: 'step' must be the step number shown (an integer >= 0), got "
                      f"{step!r}")
    action, node = data.get("action"), data.get("node")
    if (action is None) == (node is None):
        raise Refused("move: give exactly one of 'action' (a move's name) or 'node' (the index "
                      "of a neighbouring node)")
    if action is not None and (not isinstance(action, str) or len(action) > 32):
        raise Refused(f"move: 'action' must be a move's name, got {action!r}")
    if node is not None and (isinstance(node, bool) or not isinstance(node, int)):
        raise Refused(f"move: 'node' must be a node index, got {node!r}")
    return Move(step, action, node)
