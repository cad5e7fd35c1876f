"""The standard sailing graph as NodeSpecs: sim, one perception per boat, agent, and a teacher.

The teacher is either the scripted tacking teacher (``autopilot``: lockstep, fast) or a human
at the keyboard (``keyboard``: realtime; ``keyboard_node`` + ``teleop_node``).
"""

from __future__ import annotations

from dataclasses import dataclass

from sail_bringup.graph import NodeSpec

TEACHERS = ("autopilot", "keyboard")


@dataclass(frozen=True)
class GraphConfig:
    """What the runner varies; everything else keeps the nodes' own defaults."""

    boats: tuple[str, ...] = ("teacher", "robot1", "robot2")
    teacher_boat: str = "teacher"
    teacher: str = "autopilot"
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
    agent_parameters: tuple[tuple[str, object], ...] = ()  # more agent_node parameters (name, value)

    @property
    def mode(self) -> str:
        """A human teaches in realtime; the scripted teacher answers every lockstep frame."""
        return "realtime" if self.teacher == "keyboard" else "lockstep"


def graph_specs(cfg: GraphConfig) -> list[NodeSpec]:
    """The nodes of the graph, in start order (the sim first: the others read its world description).
    The world (course, contact rule) is configured on the sim alone."""
    if cfg.teacher not in TEACHERS:
        raise ValueError(f"teacher must be one of {TEACHERS}, got {cfg.teacher!r}")
    boats = list(cfg.boats)
    mode = cfg.mode
    specs = [
        NodeSpec("sail_sim", "sim_node", parameters={
            "boats": boats, "mode": mode, "course_file": cfg.course_file, "seed": cfg.seed,
            "lockstep_timeout": cfg.lockstep_timeout_s, "contact_resets_to_start": cfg.contact_resets_to_start,
        }),
    ]
    specs += [
        NodeSpec("sail_perception", "perception_node", namespace=f"/{boat}", parameters={"mode": mode})
        for boat in boats
    ]
    specs.append(NodeSpec("sail_agent", "agent_node", parameters={
        "boats": boats, "teacher_boats": [cfg.teacher_boat], "mode": mode, "m": cfg.m, "seed": cfg.seed,
        "discretiser": cfg.discretiser, "teach_rounds": cfg.teach_rounds, "anchor_steps": cfg.anchor_steps,
        "total_steps": cfg.total_steps, "measure_every_steps": cfg.measure_every_steps,
        "checkpoint_path": cfg.checkpoint_path, "checkpoint_interval_steps": cfg.checkpoint_interval_steps,
        "resume": cfg.resume, "evaluate": cfg.evaluate, **dict(cfg.agent_parameters),
    }))
    if cfg.teacher == "autopilot":
        specs.append(NodeSpec("sail_teleop", "autopilot_node", parameters={"boat": cfg.teacher_boat, "mode": mode}))
    else:
        specs.append(NodeSpec("sail_teleop", "teleop_node", parameters={
            "cmd_vel_topic": f"/{cfg.teacher_boat}/cmd_vel",
        }))
    return specs
