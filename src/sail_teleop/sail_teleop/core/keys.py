"""The keyboard side of the human teacher, free of ROS: key decoding and the key-hold model.

A terminal does not report key releases. It sends one event when a key goes down,
then, after the keyboard's repeat delay (typically 250-660 ms), one auto-repeat
event per repeat interval (typically 25-40 per second) while the key stays down.
``KeyState`` turns that event stream back into "held / not held", like ROS's
``key_teleop``: a key counts as held for ``hold_timeout_s`` after its first press
(long enough to bridge the repeat delay) and for ``repeat_timeout_s`` after an
auto-repeat (a few repeat intervals, so the boat stops turning soon after release).

``KeyDecoder`` turns the raw bytes that a terminal in raw mode delivers into key
names: arrows by name (``left``, ``right``, ``up``, ``down``), ``space``,
``escape`` (ESC alone), ``enter``, ``tab``, ``backspace``, and any other printable
character as itself; Ctrl-C and Ctrl-D become ``QUIT``.
"""

from __future__ import annotations

import codecs
from collections.abc import Iterable
from dataclasses import dataclass, field
import math

# The sign of a held turn (the yaw rate's: REP-103, counter-clockwise positive).
CCW = 1
NO_TURN = 0
CW = -1

HOLD_TIMEOUT_S = 0.7  # a first press counts as held this long: bridges a keyboard's repeat delay
REPEAT_TIMEOUT_S = 0.15  # an auto-repeat counts as held this long: a few repeat intervals

QUIT = "\x03"  # the decoder's name for Ctrl-C / Ctrl-D: a request to quit, never published
ESC = 0x1B

_ARROWS = {"A": "up", "B": "down", "C": "right", "D": "left"}
_CONTROL_NAMES = {"\r": "enter", "\n": "enter", "\t": "tab", "\x7f": "backspace", "\x08": "backspace"}
_QUIT_BYTES = {"\x03", "\x04"}


@dataclass(frozen=True)
class KeyBindings:
    """Which key names turn the boat left or right, or stop the turn at once."""

    left_keys: tuple[str, ...] = ("left",)
    right_keys: tuple[str, ...] = ("right",)
    stop_keys: tuple[str, ...] = ("space", "down")

    def __post_init__(self):
        groups = {"left_keys": self.left_keys, "right_keys": self.right_keys, "stop_keys": self.stop_keys}
        seen: dict[str, str] = {}
        for name, keys in groups.items():
            if not keys:  # the teacher could not turn that way, or not end a turn
                raise ValueError(f"{name} is empty: every action needs at least one key")
            for key in keys:
                if not key:
                    raise ValueError(f"{name} holds an empty key name")
                if key in seen:
                    raise ValueError(f"key {key!r} is bound twice: in {seen[key]} and {name}")
                seen[key] = name


@dataclass
class KeyState:
    """The key-hold model of teleop_node: key events in, a yaw-rate command out.

    - A press of a left (right) key makes that direction the held one, timed from now.
    - The same key again within its hold window is an auto-repeat: it extends the hold
      by ``repeat_timeout_s`` (shorter than the first ``hold_timeout_s``, which must
      bridge the keyboard's repeat delay).
    - Both turn keys: the later press wins. A terminal only auto-repeats the key that
      went down last, so this is also what holding both keys gives.
    - A stop key ends the turn at once; other keys are ignored.
    - ``command(now_s)`` is ``+turn_rate_radps`` (left, counter-clockwise) or
      ``-turn_rate_radps`` (right) while held, else 0; the turn rate is the world's
      (``WorldDescription.turn_rate_radps``). A clock that runs backwards (a sim reset)
      ends the hold rather than extending it.
    """

    turn_rate_radps: float
    hold_timeout_s: float = HOLD_TIMEOUT_S
    repeat_timeout_s: float = REPEAT_TIMEOUT_S
    bindings: KeyBindings = field(default_factory=KeyBindings)
    direction: int = NO_TURN
    held_since_s: float = -math.inf
    held_until_s: float = -math.inf

    def __post_init__(self):
        for name in ("turn_rate_radps", "hold_timeout_s", "repeat_timeout_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {value}")

    def press(self, key: str, now_s: float) -> bool:
        """Register one key event at ``now_s``; True if the key is bound to something."""
        if key in self.bindings.left_keys:
            self._turn(CCW, now_s)
        elif key in self.bindings.right_keys:
            self._turn(CW, now_s)
        elif key in self.bindings.stop_keys:
            self.release()
        else:
            return False
        return True

    def _turn(self, direction: int, now_s: float) -> None:
        repeating = direction == self.direction and self.held_since_s <= now_s <= self.held_until_s
        if repeating:
            self.held_until_s = max(self.held_until_s, now_s + self.repeat_timeout_s)
        else:
            self.direction = direction
            self.held_since_s = now_s
            self.held_until_s = now_s + self.hold_timeout_s

    def release(self) -> None:
        """End any turn now."""
        self.direction = NO_TURN
        self.held_since_s = -math.inf
        self.held_until_s = -math.inf

    def held(self, now_s: float) -> int:
        """The turn held at ``now_s``: CCW (+1, left), CW (-1, right) or NO_TURN (0)."""
        if self.direction != NO_TURN and self.held_since_s <= now_s <= self.held_until_s:
            return self.direction
        return NO_TURN

    def command(self, now_s: float) -> float:
        """The yaw-rate command (rad/s, counter-clockwise positive) at ``now_s``."""
        return self.held(now_s) * self.turn_rate_radps


class KeyDecoder:
    """Raw terminal bytes to key names, across reads that may split an escape sequence.

    ``feed(data)`` returns the keys complete so far; a lone ESC or an unfinished
    sequence stays pending. ``flush()`` (called when no byte followed within the
    escape timeout) turns a pending lone ESC into ``escape`` and drops an unfinished
    sequence. CSI (``ESC [``) and SS3 (``ESC O``) arrows map to their names; other
    escape sequences (function keys, Home, ...) are dropped, as are control bytes
    without a name. Text is decoded as UTF-8.
    """

    def __init__(self):
        self._utf8 = codecs.getincrementaldecoder("utf-8")(errors="replace")
        self._pending = ""

    @property
    def pending(self) -> bool:
        """True while an escape sequence has started but not ended."""
        return bool(self._pending)

    def feed(self, data: bytes) -> list[str]:
        """Decode ``data``; return the completed key names in order."""
        text = self._pending + self._utf8.decode(data)
        self._pending = ""
        keys: list[str] = []
        i = 0
        n = len(text)
        while i < n:
            ch = text[i]
            if ch != "\x1b":
                keys.extend(self._plain(ch))
                i += 1
                continue
            end = self._sequence_end(text, i)
            if end is None:  # unfinished: wait for more bytes or the escape timeout
                self._pending = text[i:]
                break
            sequence = text[i:end]
            if sequence == "\x1b\x1b":  # ESC ESC: the first is a lone ESC
                keys.append("escape")
                i += 1
                continue
            name = _ARROWS.get(sequence[-1]) if len(sequence) >= 3 else None
            if name is not None:
                keys.append(name)
            elif len(sequence) == 2 and sequence[1] not in "[O":  # Alt+key: ESC then the key
                keys.append("escape")
                keys.extend(self._plain(sequence[1]))
            i = end
        return keys

    def flush(self) -> list[str]:
        """End of a pause after ESC: a lone pending ESC is the escape key."""
        pending, self._pending = self._pending, ""
        return ["escape"] if pending == "\x1b" else []

    @staticmethod
    def _plain(ch: str) -> list[str]:
        if ch in _QUIT_BYTES:
            return [QUIT]
        if ch == " ":
            return ["space"]
        if ch in _CONTROL_NAMES:
            return [_CONTROL_NAMES[ch]]
        if ch.isprintable():
            return [ch]
        return []

    @staticmethod
    def _sequence_end(text: str, start: int) -> int | None:
        """The end index of the escape sequence at ``start``, or None if it is unfinished."""
        i = start + 1
        if i >= len(text):
            return None
        if text[i] == "O":  # SS3: one final character
            return i + 2 if i + 1 < len(text) else None
        if text[i] != "[":
            return i + 1  # ESC + one character (Alt+key, or ESC ESC)
        i += 1
        while i < len(text):  # CSI: parameters and intermediates 0x20-0x3F, then a final 0x40-0x7E
            code = ord(text[i])
            if 0x40 <= code <= 0x7E:
                return i + 1
            if not 0x20 <= code <= 0x3F:
                return i  # malformed: end the sequence before the stray character
            i += 1
        return None


def decode_all(chunks: Iterable[bytes]) -> list[str]:
    """Decode a whole byte stream (each chunk one read), flushing a trailing ESC."""
    decoder = KeyDecoder()
    keys: list[str] = []
    for chunk in chunks:
        keys.extend(decoder.feed(chunk))
    keys.extend(decoder.flush())
    return keys

