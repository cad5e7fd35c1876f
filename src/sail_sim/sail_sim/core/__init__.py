"""The ROS-free core of the sailing world: config, course, world, referee, sensors; the sim's answers and stepping.

See ``World``'s docstring for the spec (state, units, frames, rewards, events).
"""

from sail_sim.core.answers import Answers
from sail_sim.core.chart import Chart
from sail_sim.core.config import WorldConfig
from sail_sim.core.course import (
    MIN_START_CLEARANCE_M,
    Course,
    CourseError,
    default_course,
    shipped_course,
    write_course_yaml,
)
from sail_sim.core.description import describe, world_of
from sail_sim.core.lakes import LakeConfig, LakeError, diameter_m, draw_lake
from sail_sim.core.referee import Referee, TrueWinds, compile_referee, wire_events
from sail_sim.core.stepping import Lockstep, Pacing, RealtimeSchedule
from sail_sim.core.world import EVENT_NAMES, Observation, StepResult, World, compile_kernels, steady_state_polar

__all__ = [
    "compile_kernels",
    "compile_referee",
    "EVENT_NAMES",
    "Answers",
    "Chart",
    "MIN_START_CLEARANCE_M",
    "Course",
    "CourseError",
    "LakeConfig",
    "LakeError",
    "Lockstep",
    "Pacing",
    "Observation",
    "RealtimeSchedule",
    "Referee",
    "StepResult",
    "TrueWinds",
    "World",
    "WorldConfig",
    "default_course",
    "describe",
    "diameter_m",
    "draw_lake",
    "shipped_course",
    "steady_state_polar",
    "wire_events",
    "write_course_yaml",
    "world_of",
]
