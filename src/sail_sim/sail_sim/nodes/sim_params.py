"""sim_node's parameters: declared once (ranges, reasons), read into ``SimParams``; the world is set here."""

from __future__ import annotations

from dataclasses import dataclass

from rclpy.exceptions import InvalidParameterValueException
from sail_common.params import ParamSpec
from sail_common.qos import PACING_WINDOW_FRAMES, STEPPING_MODES

from sail_sim.core import Course, CourseError, WorldConfig, default_course

_D = WorldConfig()
ALL_BOATS = "*"
MAX_REWARD = 1.0e9


def _names_fault(value: list) -> str | None:
    if any(not n or not n.replace("_", "a").isalnum() or n[0].isdigit() for n in value):
        return f"boat names must be non-empty ROS name tokens, got {value}"
    if len(set(value)) != len(value):
        return f"boat names must be unique, got {value}"
    return None


def _n_rays_fault(value: int) -> str | None:
    return None if value % 4 == 0 else f"n_rays must be a multiple of 4, got {value}"


def _world(name: str, description: str, low: float, high: float) -> ParamSpec:
    return ParamSpec(name, getattr(_D, name), description, low=low, high=high, read_only=True)


SPECS = [
    ParamSpec("boats", ["teacher", "robot1", "robot2"], "names of the boats, each under /<boat>/",
              read_only=True, check=lambda v: _names_fault(v) or (None if v else "boats must not be empty")),
    ParamSpec("mode", "realtime", "stepping mode", choices=STEPPING_MODES, read_only=True),
    ParamSpec("lockstep_boats", [ALL_BOATS], f"boats the lockstep waits for; [{ALL_BOATS!r}] = all boats",
              read_only=True, check=lambda v: None if v == [ALL_BOATS] else _names_fault(v) or (
                  None if v else f"lockstep_boats must name a boat ([{ALL_BOATS!r}] = all boats)")),
    ParamSpec("twist_boats", [], "boats whose cmd_vel is a plain geometry_msgs/Twist (no stamp): each is taken "
              "on arrival as the answer to the newest frame published", read_only=True, check=_names_fault),
    ParamSpec("lockstep_timeout", 1.0, "wall time (s) lockstep waits for answers before it steps anyway",
              low=0.001, high=3600.0, read_only=True),
    ParamSpec("lockstep_start_timeout", 30.0, "wall time (s) lockstep waits for its listeners and controllers "
              "before frame 0, and then for the answers to frame 0; past it frame 0 waits only while a node of the "
              "graph is seen starting", low=0.001, high=3600.0, read_only=True),
    ParamSpec("realtime_start_timeout", 5.0, "wall time (s) realtime waits for every boat's controller and the "
              "listeners before frame 0; past it frame 0 waits only while a node of the graph is seen starting",
              low=0.0, high=3600.0, read_only=True),
    ParamSpec("hold_until_command", [], "boats whose first cmd_vel the world waits for: it stays at frame 0 "
              "(published, not stepped) until each of them has sent one (a human teacher's first key); [] = none",
              read_only=True, check=_names_fault),
    ParamSpec("lockstep_start_after", [], "latched std_msgs/Bool topics that must say true before lockstep's frame 0 "
              "(a bag recorder's ~/ready: it has matched every topic it records); [] = none", read_only=True),
    ParamSpec("lockstep_paced_by", [], "rosgraph_msgs/Clock topics on which a node that must take every frame (a bag "
              "recorder's ~/progress) says the newest frame it has taken all of: lockstep publishes at most "
              f"{PACING_WINDOW_FRAMES} frames ahead of each; [] = none", read_only=True),
    ParamSpec("course_file", "", "YAML course file; '' = the default course", read_only=True),
    ParamSpec("seed", 0, "seed of the wind variation", low=0, high=2**31 - 1, read_only=True),
    _world("frame_rate_hz", "frames per second of sim time", 1.0, 1000.0),
    _world("true_wind_speed_mps", "true wind speed (m/s)", 0.0, 50.0),
    _world("true_wind_from_deg", "direction the true wind blows FROM, CCW from east (deg; 22.5 = ENE)",
           -360.0, 360.0),
    _world("max_turn_deg_per_frame", "largest heading change per frame (deg)", 0.01, 45.0),
    ParamSpec("contact_resets_to_start", _D.contact_resets_to_start,
              "on boundary contact put the boat back to its start (else it stays just inside)", read_only=True),
    _world("dead_zone_half_angle_deg", "half-angle of the dead zone around the wind-from direction (deg)",
           0.0, 180.0),
    _world("stall_speed_mps", "below this speed in the dead zone a boat has stalled (m/s)", 0.0, 50.0),
    _world("wind_shift_std_deg", "std of seeded wind shifts (deg); 0 = off", 0.0, 90.0),
    _world("wind_gust_std_fraction", "std of seeded gusts as a fraction of the wind speed; 0 = off", 0.0, 1.0),
    _world("restart_every_rounds", "a boat that completes this many rounds since its start is put back at a varied "
           "start; 0 = never", 0, 1_000_000),
    _world("restart_start_jitter_m", "a restart's start: the course start moved within this radius (m)", 0.0, 1000.0),
    _world("restart_heading_jitter_deg", "and turned within +- this (deg)", 0.0, 180.0),
    _world("reward_target", "reward for entering the current target; every other reward is below it",
           1.0, MAX_REWARD),
    _world("reward_boundary", "reward for a boundary contact", -MAX_REWARD, MAX_REWARD),
    _world("reward_stall", "reward for a stall", -MAX_REWARD, MAX_REWARD),
    _world("reward_step", "reward of any other frame", -MAX_REWARD, MAX_REWARD),
    ParamSpec("n_rays", _D.n_rays, "rays per range scan, evenly over the circle from the bow (a multiple of 4)",
              low=4, high=3600, read_only=True, check=_n_rays_fault),
    ParamSpec("publish_scans", True, "publish each boat's scan/target and scan/boundary; false = leave them to "
              "other nodes (chart_ranger_node)", read_only=True),
    ParamSpec("publish_referee", True, "publish each boat's reward and event; false = leave them to another node "
              "(referee_node)", read_only=True),
    ParamSpec("markers_rate_hz", 5.0, "wall-clock rate of /course/markers updates", low=0.1, high=100.0,
              read_only=True),
]

# The parameters that are WorldConfig fields of the same name.
WORLD_FIELDS = ("frame_rate_hz", "true_wind_speed_mps", "true_wind_from_deg", "max_turn_deg_per_frame",
                "contact_resets_to_start", "dead_zone_half_angle_deg", "stall_speed_mps", "wind_shift_std_deg",
                "wind_gust_std_fraction", "restart_every_rounds", "restart_start_jitter_m",
                "restart_heading_jitter_deg", "reward_target", "reward_boundary", "reward_stall", "reward_step",
                "n_rays", "seed")

# The parameters that select the world's description (world_node declares these alone, as sim_node declares them).
WORLD_SPECS = [s for s in SPECS if s.name in ("boats", "course_file", *WORLD_FIELDS)]


def world_parts(p) -> tuple[WorldConfig, Course]:
    """The WorldConfig and Course that ``p`` (SimParams, or any object with WORLD_SPECS' names) selects; a refused
    value raises InvalidParameterValueException naming its parameter."""
    try:
        course = Course.from_yaml(p.course_file) if p.course_file else default_course()
    except CourseError as exc:
        raise InvalidParameterValueException("course_file", p.course_file, str(exc)) from None
    try:
        config = WorldConfig(**{name: getattr(p, name) for name in WORLD_FIELDS})
    except ValueError as exc:
        name = next((n for n in WORLD_FIELDS if n in str(exc)), "reward_target")
        raise InvalidParameterValueException(name, getattr(p, name), str(exc)) from None
    return config, course


@dataclass(frozen=True)
class SimParams:
    """The node's parameters (see SPECS for descriptions and ranges)."""

    boats: list
    mode: str
    lockstep_boats: list
    twist_boats: list
    lockstep_timeout: float
    lockstep_start_timeout: float
    realtime_start_timeout: float
    hold_until_command: list
    lockstep_start_after: list
    lockstep_paced_by: list
    course_file: str
    seed: int
    frame_rate_hz: float
    true_wind_speed_mps: float
    true_wind_from_deg: float
    max_turn_deg_per_frame: float
    contact_resets_to_start: bool
    dead_zone_half_angle_deg: float
    stall_speed_mps: float
    wind_shift_std_deg: float
    wind_gust_std_fraction: float
    restart_every_rounds: int
    restart_start_jitter_m: float
    restart_heading_jitter_deg: float
    reward_target: float
    reward_boundary: float
    reward_stall: float
    reward_step: float
    n_rays: int
    publish_scans: bool
    publish_referee: bool
    markers_rate_hz: float

    @property
    def lockstep(self) -> list:
        """The boats lockstep waits for (none in realtime)."""
        if self.mode != "lockstep":
            return []
        return list(self.boats) if self.lockstep_boats == [ALL_BOATS] else list(self.lockstep_boats)
