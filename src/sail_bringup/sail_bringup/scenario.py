"""The standard sailing graph as NodeSpecs, read from sail_bringup's launch files: sim, one perception
per boat, agent, and a teacher; without the sim's sensors (``sim_sensors`` false) also the referee and
a chart ranger per boat. ``boat_specs``: a real boat's graph (``boat.launch.xml``) replaying a recorded
NMEA log on the log's clock.

The teacher is the scripted tacking teacher (``autopilot``: lockstep, fast), a human at the keyboard
(``keyboard``: realtime; ``keyboard_node`` + ``teleop_node``, and ``web_console_node``, the teacher's console
in the browser, whose keys steer too), or a model of a person at that keyboard (``person-model``: the same
realtime graph with ``person_node`` typing the keys; ``teacher.launch.xml person_model:=true``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

from sail_bringup.graph import NodeSpec
from sail_bringup.launch_file import LaunchReader, package_share

TEACHERS = ("autopilot", "keyboard", "person-model")
LAUNCH_FILES = {"autopilot": "lockstep.launch.xml", "keyboard": "teacher.launch.xml",
                "person-model": "teacher.launch.xml"}
HUMAN_TEACHERS = ("keyboard", "person-model")  # realtime, through teleop_node
SPLIT_LAUNCH_FILE = "split.launch.xml"  # the autopilot's graph without the sim's scans and referee
BOAT_LAUNCH_FILE = "boat.launch.xml"  # a real boat's graph: no sim


@dataclass(frozen=True)
class GraphConfig:
    """What the runner varies; everything else keeps the nodes' own defaults."""

    boats: tuple[str, ...] = ("teacher", "robot1", "robot2")
    teacher_boat: str = "teacher"
    teacher: str = "autopilot"
    learner: str = ""  # a sail_agent preset; '' = the launch file's (paper; bc_takeover for a human teacher)
    m: int = 100
    seed: int = 0
    discretiser: str = "random"
    teach_rounds: int = 10
    anchor_steps: int = 500_000
    total_steps: int = 3_000_000
    measure_every_steps: int = 10_000
    checkpoint_path: str = ""
    checkpoint_interval_steps: int = 100_000
    resume: bool = False
    evaluate: bool = False
    course_file: str = ""
    lockstep_timeout_s: float = 2.0
    contact_resets_to_start: bool = False  # the sim's default: a boat that touches keeps its place
    restart_every_rounds: int = 0  # every boat restarts at a varied start after this many rounds (0 = never)
    sim_sensors: bool = True  # False: the sim's physics only, the scans and rewards from the chart rangers and referee
    agent_parameters: tuple[tuple[str, object], ...] = ()  # more agent_node parameters (name, value)
    sim_parameters: tuple[tuple[str, object], ...] = ()  # more sim_node parameters (name, value)
    autopilot_parameters: tuple[tuple[str, object], ...] = ()  # more autopilot_node parameters (name, value)

    @property
    def mode(self) -> str:
        """A human teaches in realtime; the scripted teacher answers every lockstep frame."""
        return "realtime" if self.teacher in HUMAN_TEACHERS else "lockstep"


def launch_arguments(cfg: GraphConfig) -> dict[str, object]:
    """The launch files' arguments for ``cfg`` (three boats: the teacher's and two robots)."""
    robots = [b for b in cfg.boats if b != cfg.teacher_boat]
    if len(cfg.boats) != 3 or len(robots) != 2:
        raise ValueError(f"the launch files run three boats, the teacher's among them; got {list(cfg.boats)} "
                         f"with teacher boat {cfg.teacher_boat!r}")
    return {
        "boats": f"[{', '.join(cfg.boats)}]", "teacher_boat": cfg.teacher_boat, "robot1": robots[0],
        "robot2": robots[1], "m": cfg.m, "seed": cfg.seed,
        "discretiser": cfg.discretiser, "teach_rounds": cfg.teach_rounds, "anchor_steps": cfg.anchor_steps,
        "total_steps": cfg.total_steps, "measure_every_steps": cfg.measure_every_steps,
        "checkpoint": cfg.checkpoint_path, "checkpoint_interval_steps": cfg.checkpoint_interval_steps,
        "resume": cfg.resume, "evaluate": cfg.evaluate, "course_file": cfg.course_file,
        "lockstep_timeout": float(cfg.lockstep_timeout_s), "contact_resets_to_start": cfg.contact_resets_to_start,
        "sim_sensors": cfg.sim_sensors, "restart_every_rounds": cfg.restart_every_rounds,
        **({"learner": cfg.learner} if cfg.learner else {}),
        **({"person_model": True, "person_seed": cfg.seed} if cfg.teacher == "person-model" else {}),
    }


def graph_specs(cfg: GraphConfig, package_share: Callable[[str], Path] = package_share) -> list[NodeSpec]:
    """The nodes of the graph, in start order (the sim first: the others read its world description), as
    sail_bringup's launch file for the teacher starts them (``lockstep.launch.xml`` for the autopilot, or
    ``split.launch.xml`` without ``sim_sensors``; ``teacher.launch.xml`` for the keyboard), with ``cfg``'s
    arguments; ``package_share`` resolves ``$(find-pkg-share)`` (the source tree, or a colcon install's share
    folders)."""
    if cfg.teacher not in TEACHERS:
        raise ValueError(f"teacher must be one of {TEACHERS}, got {cfg.teacher!r}")
    name = SPLIT_LAUNCH_FILE if cfg.teacher == "autopilot" and not cfg.sim_sensors else LAUNCH_FILES[cfg.teacher]
    launch = package_share("sail_bringup") / "launch" / name
    specs = LaunchReader(package_share).specs(launch, launch_arguments(cfg))
    for executable, parameters in (("agent_node", cfg.agent_parameters), ("sim_node", cfg.sim_parameters),
                                   ("autopilot_node", cfg.autopilot_parameters)):
        specs = with_parameters(specs, executable, parameters)
    return specs


def with_parameters(specs: list[NodeSpec], executable: str,
                    parameters: tuple[tuple[str, object], ...]) -> list[NodeSpec]:
    """``specs`` with more parameters (name, value) for the nodes of ``executable``."""
    extra = dict(parameters)
    return [replace(s, parameters={**s.parameters, **extra}) if s.executable == executable else s for s in specs]


@dataclass(frozen=True)
class ReplayConfig:
    """A recorded NMEA log replayed through a real boat's graph, the agent greedy from a checkpoint."""

    log_file: str
    course_file: str  # the log's course, with its datum
    checkpoint_path: str
    replay: str = "recorded_pace"  # or fast
    replay_rate: float = 1.0  # recorded_pace's speed
    contact_resets_to_start: bool = False
    agent_parameters: tuple[tuple[str, object], ...] = ()  # the checkpoint's settings (name, value)


def boat_specs(cfg: ReplayConfig, package_share: Callable[[str], Path] = package_share) -> list[NodeSpec]:
    """The nodes of ``boat.launch.xml`` (the boat its default) with nmea_node replaying ``cfg.log_file`` on the
    log's clock (``log_clock``), and the agent evaluating from ``cfg.checkpoint_path``."""
    launch = package_share("sail_bringup") / "launch" / BOAT_LAUNCH_FILE
    arguments = {"source": "file", "file": cfg.log_file, "replay": cfg.replay, "replay_rate": float(cfg.replay_rate),
                 "log_clock": True,
                 "course_file": cfg.course_file, "checkpoint": cfg.checkpoint_path, "resume": True,
                 "evaluate": True, "contact_resets_to_start": cfg.contact_resets_to_start}
    return with_parameters(LaunchReader(package_share).specs(launch, arguments), "agent_node", cfg.agent_parameters)
