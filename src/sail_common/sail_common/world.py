"""The world's description: the one source of every value the nodes derive from the world.

The owner of the world (``sim_node``) publishes it once, latched, on ``/world_description``
(std_msgs/String, JSON); every other node reads it at start-up and takes its frame rate, turn
rate, target reward, targets per round, ray count, contact rule and course from it, instead of
configuring them a second time. The headless trainer builds the same object from the same
``WorldConfig`` and course (``sail_sim.core.describe``) and passes it to the cores.

``WorldDescription.from_json`` refuses anything malformed with ``ValueError`` naming the field;
``check_same`` names both values of every field two descriptions (or a node's expectation and
the world) disagree on. Pure Python.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
import json
import math
from typing import Any

TOPIC = "/world_description"
FORMAT = "sail.world_description"
VERSION = 1


class WorldMismatch(ValueError):
    """A node's own value disagrees with the world's; the message names both."""


@dataclass(frozen=True)
class WorldDescription:
    """What every node must agree on about the world (SI units)."""

    frame_rate_hz: float
    turn_rate_radps: float  # the yaw rate of a full turn: max_turn_deg_per_frame x frame_rate_hz, in rad/s
    reward_target: float  # a reward at or above this means the boat entered its target
    targets_per_round: int  # a round is one visit of each target of the course, in order
    n_rays: int  # rays per range scan, evenly over the circle from the bow
    contact_resets_to_start: bool
    boats: tuple[str, ...]
    world: dict  # every WorldConfig field, by name
    course: dict  # Course.to_dict()

    def __post_init__(self) -> None:
        for name in ("frame_rate_hz", "turn_rate_radps"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise ValueError(f"world description: {name} must be a finite number > 0, got {value!r}")
        if not (isinstance(self.reward_target, (int, float)) and math.isfinite(self.reward_target)):
            raise ValueError(f"world description: reward_target must be finite, got {self.reward_target!r}")
        for name in ("targets_per_round", "n_rays"):
            value = getattr(self, name)
            if not (isinstance(value, int) and not isinstance(value, bool) and value >= 1):
                raise ValueError(f"world description: {name} must be an integer >= 1, got {value!r}")
        if not isinstance(self.contact_resets_to_start, bool):
            raise ValueError("world description: contact_resets_to_start must be true or false")
        if not self.boats or not all(isinstance(b, str) and b for b in self.boats):
            raise ValueError(f"world description: boats must be non-empty names, got {self.boats!r}")
        for name in ("world", "course"):
            if not isinstance(getattr(self, name), dict):
                raise ValueError(f"world description: {name} must be an object")

    @property
    def dt_s(self) -> float:
        """The duration of one frame."""
        return 1.0 / self.frame_rate_hz

    def to_json(self) -> str:
        """The JSON text, keys in their order: a course's targets are a mapping whose order is the course's."""
        data = asdict(self)
        data["boats"] = list(self.boats)
        return json.dumps({"format": FORMAT, "version": VERSION, **data})

    @classmethod
    def from_json(cls, text: str) -> WorldDescription:
        """Parse and validate a published description; ValueError names what is wrong."""
        try:
            data = json.loads(text)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"world description is not JSON: {exc}") from None
        if not isinstance(data, dict) or data.get("format") != FORMAT:
            raise ValueError(f"world description: not a {FORMAT} object")
        if data.get("version") != VERSION:
            raise ValueError(f"world description: version {data.get('version')!r}, expected {VERSION}")
        names = [f.name for f in fields(cls)]
        missing = [n for n in names if n not in data]
        if missing:
            raise ValueError(f"world description: missing {missing}")
        values: dict[str, Any] = {n: data[n] for n in names}
        if not isinstance(values["boats"], list):
            raise ValueError("world description: boats must be a list")
        values["boats"] = tuple(values["boats"])
        return cls(**values)

    def check_same(self, other: WorldDescription, other_source: str) -> None:
        """Raise ``WorldMismatch`` naming both values of every field ``other`` disagrees on."""
        diffs = [f"{f.name}: world {getattr(self, f.name)!r}, {other_source} {getattr(other, f.name)!r}"
                 for f in fields(self) if getattr(self, f.name) != getattr(other, f.name)]
        if diffs:
            raise WorldMismatch(f"{other_source} disagrees with the world: " + "; ".join(diffs))

    def expect(self, name: str, value: Any, source: str) -> None:
        """Raise ``WorldMismatch`` when ``value`` (``source``'s own idea of ``name``) differs from the world's."""
        mine = getattr(self, name)
        same = math.isclose(mine, value, rel_tol=1e-12, abs_tol=0.0) if isinstance(mine, float) else mine == value
        if not same:
            raise WorldMismatch(f"{name}: the world says {mine!r}, {source} says {value!r}")
