"""The world's description (``sail_common.world.WorldDescription``) derived from its config and course."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict

from sail_common.world import WorldDescription

from sail_sim.core.config import WorldConfig
from sail_sim.core.course import Course


def describe(config: WorldConfig, course: Course, boat_names: Sequence[str]) -> WorldDescription:
    """Every value the other nodes and cores derive from this world, computed here once."""
    return WorldDescription(
        frame_rate_hz=float(config.frame_rate_hz),
        turn_rate_radps=float(config.max_yaw_rate_radps),
        reward_target=float(config.reward_target),
        targets_per_round=len(course.targets),
        n_rays=int(config.n_rays),
        contact_resets_to_start=bool(config.contact_resets_to_start),
        boats=tuple(boat_names),
        world=asdict(config),
        course=course.to_dict(),
    )


def world_of(description: WorldDescription) -> tuple[WorldConfig, Course]:
    """The WorldConfig and Course a description was made from (for a node that models the world)."""
    return WorldConfig(**description.world), Course.from_dict(description.course, source="world description")
