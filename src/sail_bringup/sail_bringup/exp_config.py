"""The configuration of one headless run and of the paper's grid, and their command-line flags.

One ``ExperimentConfig`` holds every number of a run: the agent's (``AgentConfig``), the
world's (``WorldConfig``), the perception's (``PerceptionConfig``), the scripted teacher's
(``AutopilotConfig``), the course, and the trainer's own (wire-exact mode, evaluation,
checkpoint interval, tracks). Its defaults are the paper's wherever the paper gives a value,
because they are the cores' defaults. Every field of the four core configs has a flag:
agent fields by their own name (``--alpha``, ``--anchor-steps``), the others with a section
prefix (``--world-true-wind-speed-mps``, ``--perception-length-scale-m``,
``--teacher-<field>``); ``--steps`` is the agent's ``total_steps``.

Values the world decides have one flag, the world's: the agent's ``target_reward`` is
``--world-reward-target``, its ``targets_per_round`` the course's number of targets, the
perception's ``n_rays`` ``--world-n-rays``, the turn rate ``--world-max-turn-deg-per-frame``
x the frame rate. ``config_from_args`` derives them; an ``ExperimentConfig`` whose agent or
perception disagrees with its world is refused naming both values.
"""

from __future__ import annotations

import argparse
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field, fields, replace
import functools
import json
import math
from pathlib import Path
from typing import Any

from sail_agent.core import DISCRETISERS, LEARNERS, AgentConfig
from sail_common.world import WorldDescription
from sail_perception.core import PerceptionConfig
from sail_sim.core import Course, WorldConfig, default_course, describe

PAPER_GRID_M = (10, 20, 50, 100, 200, 500)
PAPER_GRID_SEEDS = (0, 1)
PAPER_STEPS = 3_000_000
LEARNER_SEEDS = (0, 1, 2)
TEACHER_MODELS = ("autopilot", "person-model")  # TrainerConfig.teacher_model
# The world the headless trainer gives a learner unless flags say otherwise: a learner that takes the teacher's
# takeovers also restarts every boat at a varied start every two rounds (WorldConfig.restart_every_rounds), so that
# the teacher sees the robots from many starts. A world's matter, not the agent's: in the graph it is the sim's.
LEARNER_WORLD = {"bc_takeover": {"restart_every_rounds": 2}}


def person_reaction_steps(frame_rate_hz: float) -> int:
    """The frames of a person's mean reaction time (sail_teleop's PersonConfig): what the agent takes as the
    teacher's reaction time (AgentConfig.reaction_steps) when a person, or the person-model, teaches."""
    from sail_teleop.core import PersonConfig

    return round(PersonConfig().reaction_mean_s * frame_rate_hz)


def learner_world(learner: str | None) -> dict:
    """The WorldConfig values the trainer sets for ``learner`` (LEARNER_WORLD), under the world flags given."""
    return dict(LEARNER_WORLD.get(learner or "paper", {}))


# Agent fields that get their own flags (or none): m, seed, total_steps and evaluate are set per run,
# learner names a variant; turn_rate_radps, target_reward and targets_per_round are the world's.
_AGENT_OWN_FLAGS = ("m", "seed", "total_steps", "evaluate", "discretiser", "learner", "turn_rate_radps",
                    "target_reward", "targets_per_round")


def autopilot_config_class():
    """sail_teleop's AutopilotConfig (imported late: sail_teleop loads sail_sim on first use)."""
    from sail_teleop.core import AutopilotConfig

    return AutopilotConfig


@dataclass(frozen=True)
class TrainerConfig:
    """What the headless trainer itself decides (not a core's business)."""

    boats: tuple[str, ...] = ("teacher", "robot1", "robot2")
    teacher_boats: tuple[str, ...] = ("teacher",)
    # Round to float32 wherever the ROS messages do (LaserScan ranges, the state and reward records),
    # so that the lockstep node graph follows the same trajectory.
    wire_exact: bool = False
    checkpoint_every_steps: int = 250_000  # frames between resume files (and agent checkpoints)
    track_last_steps: int = 20_000  # the last frames of training whose poses are kept (Fig. 1)
    track_every_steps: int = 4  # keep every n-th pose of them
    evaluate_rounds: int = 0  # K: greedy evaluation rounds after training (0 = none)
    evaluate_max_steps: int = 20_000  # frames an evaluation round may last before it counts as failed
    # R: rounds each boat sails in a row per evaluation round, not put back between them (R x evaluate_max_steps
    # frames at most); the clean-round rate over all K x R rounds stands beside the first round's
    evaluate_rounds_in_a_row: int = 5
    evaluate_start_jitter_m: float = 5.0  # evaluation starts: uniform in a disc of this radius about a start
    evaluate_heading_jitter_deg: float = 45.0  # and a heading uniform within +- this of the start's
    evaluate_held_out: bool = False  # evaluate also under wind shifts and gusts, and on a held-out course
    evaluate_held_out_course: str = ""  # that course's file ('' = sail_sim's config/course_lake.yaml)
    curve_every_steps: int = 250_000  # frames between the learning curve's points
    curve_rounds: int = 0  # greedy rounds per point, on a copy of the agent that does not learn (0 = no curve)
    label: str = ""  # a name for the run's configuration (a learner variant), the start of its folder name
    # A rosbag2 file of a recorded session whose teacher's frames replace the scripted teacher ('' = none);
    # see exp_teacher_bag. An absolute path, so a resumed run finds it from anywhere.
    teacher_bag: str = ""
    # Steps after each phase change in which the bag's teacher may still be anchored or released as before: a
    # realtime sim steps on its clock, so it may apply the agent's anchoring late (a lockstep session: 0).
    teacher_bag_anchor_lag: int = 0
    # The generated lake the run sails (--lake SEED: sail_teleop's sailable_lake of that seed), None when the course
    # is a file's or the default; a run's files name it only when it is set.
    lake_seed: int | None = None
    # Many lakes in one run: the generated lakes of these seeds sailed in turn, lake_every_steps frames each
    # (every boat put at the next lake's starts; the course above is the first's); () = the course alone.
    train_lakes: tuple[int, ...] = ()
    lake_every_steps: int = 20_000
    # Evaluate also on the generated lakes of these seeds, each K rounds, pooled (lakes never trained on).
    evaluate_lakes: tuple[int, ...] = ()
    # Who sails the teacher's boat: the scripted teacher ("autopilot"), or the scripted teacher's decisions typed by a
    # person's hands ("person-model": sail_teleop's PersonTeacher, its reaction times and slips seeded by the run's
    # seed), as person_node types them on the graph.
    teacher_model: str = "autopilot"

    def __post_init__(self):
        problems = []
        if not self.boats or len(set(self.boats)) != len(self.boats):
            problems.append(f"boats must be non-empty and distinct, got {list(self.boats)}")
        if not set(self.teacher_boats) <= set(self.boats) or len(self.teacher_boats) != 1:
            problems.append(f"teacher_boats must be one of the boats, got {list(self.teacher_boats)}")
        for name in ("checkpoint_every_steps", "track_every_steps", "evaluate_max_steps", "evaluate_rounds_in_a_row",
                     "curve_every_steps"):
            if getattr(self, name) < 1:
                problems.append(f"{name} = {getattr(self, name)} must be >= 1")
        for name in ("track_last_steps", "evaluate_rounds", "curve_rounds", "teacher_bag_anchor_lag"):
            if getattr(self, name) < 0:
                problems.append(f"{name} = {getattr(self, name)} must be >= 0")
        for name in ("evaluate_start_jitter_m", "evaluate_heading_jitter_deg"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                problems.append(f"{name} = {value} must be finite and >= 0")
        problems += self._lake_problems()
        if self.teacher_model not in TEACHER_MODELS:
            problems.append(f"teacher_model = {self.teacher_model!r} must be one of {TEACHER_MODELS}")
        if problems:
            raise ValueError("invalid TrainerConfig: " + "; ".join(problems))


    def _lake_problems(self) -> list[str]:
        problems = []
        if self.lake_seed is not None and not (isinstance(self.lake_seed, int) and self.lake_seed >= 0):
            problems.append(f"lake_seed = {self.lake_seed!r} must be None or an int >= 0")
        for name in ("train_lakes", "evaluate_lakes"):
            if any(isinstance(v, bool) or not isinstance(v, int) or v < 0 for v in getattr(self, name)):
                problems.append(f"{name} = {getattr(self, name)!r} must be lake seeds (ints >= 0)")
        if self.lake_every_steps < 1:
            problems.append(f"lake_every_steps = {self.lake_every_steps} must be >= 1")
        return problems


@dataclass(frozen=True)
class ExperimentConfig:
    """Every number of one run."""

    agent: AgentConfig = field(default_factory=AgentConfig)
    world: WorldConfig = field(default_factory=WorldConfig)
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    teacher: Any = None  # sail_teleop AutopilotConfig (None: its defaults)
    course: dict = field(default_factory=lambda: default_course().to_dict())  # Course.to_dict() form
    trainer: TrainerConfig = field(default_factory=TrainerConfig)

    def __post_init__(self):
        if self.teacher is None:
            object.__setattr__(self, "teacher", autopilot_config_class()())
        world = self.description
        object.__setattr__(self, "agent", self.agent.in_world(world, "the agent config"))
        world.expect("n_rays", self.perception.n_rays, "the perception config (n_rays)")

    @property
    def description(self) -> WorldDescription:
        """The world's description, as sim_node publishes it for this world."""
        return describe(self.world, self.make_course(), self.trainer.boats)

    @property
    def run_name(self) -> str:
        """The run's folder name: the label and seed, or discretiser (learner, when not the paper's), m, seed."""
        a = self.agent
        if self.trainer.label:
            return f"{self.trainer.label}_seed{a.seed}"
        method = a.discretiser if not a.network else a.learner
        return f"{method}_m{a.m:03d}_seed{a.seed}"

    def make_course(self) -> Course:
        return Course.from_dict(self.course)

    def course_at(self, step: int) -> Course:
        """The course sailed from frame ``step`` on: with ``train_lakes`` the lake of that stretch, else the course."""
        t = self.trainer
        if not t.train_lakes:
            return self.make_course()
        return lake_course(t.train_lakes[(step // t.lake_every_steps) % len(t.train_lakes)], self.world)

    def as_dict(self) -> dict:
        """Every value, JSON-ready (tuples become lists); the trainer's lake values only when they are set."""
        trainer = asdict(self.trainer)
        if trainer["lake_seed"] is None:
            del trainer["lake_seed"]
        if not trainer["train_lakes"]:
            del trainer["train_lakes"], trainer["lake_every_steps"]
        if not trainer["evaluate_lakes"]:
            del trainer["evaluate_lakes"]
        return json.loads(json.dumps({
            "agent": asdict(self.agent), "world": asdict(self.world), "perception": asdict(self.perception),
            "teacher": asdict(self.teacher), "course": self.course, "trainer": trainer,
        }))

    @classmethod
    def from_dict(cls, data: dict) -> ExperimentConfig:
        trainer = dict(data["trainer"])
        for name in ("boats", "teacher_boats", "train_lakes", "evaluate_lakes"):
            if name in trainer:
                trainer[name] = tuple(trainer[name])
        return cls(agent=AgentConfig(**data["agent"]), world=WorldConfig(**data["world"]),
                   perception=PerceptionConfig(**data["perception"]),
                   teacher=autopilot_config_class()(**data["teacher"]), course=data["course"],
                   trainer=TrainerConfig(**trainer))

    def training_differences(self, other: ExperimentConfig) -> list[str]:
        """The values (as 'section.name: ours vs theirs') that make ``other`` a different training run;
        the evaluation settings may differ, since evaluation runs after training from the checkpoint."""
        ours, theirs = self.as_dict(), other.as_dict()
        for d in (ours, theirs):
            for name in list(d["trainer"]):
                if name.startswith("evaluate_"):
                    del d["trainer"][name]
        out = []
        for section in ours:
            a, b = ours[section], theirs.get(section)
            if section == "course":
                if a != b:
                    out.append("course differs")
                continue
            for name in sorted(set(a) | set(b or {})):
                if a.get(name) != (b or {}).get(name):
                    out.append(f"{section}.{name}: {a.get(name)!r} vs {(b or {}).get(name)!r}")
        return out


# --- command-line flags ---------------------------------------------------------------------

def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def _parse_bool(text: str) -> bool:
    lowered = text.strip().lower()
    if lowered in ("1", "true", "yes", "on"):
        return True
    if lowered in ("0", "false", "no", "off"):
        return False
    raise argparse.ArgumentTypeError(f"expected true or false, got {text!r}")


def _add_dataclass_flags(group, cls, dest_prefix: str, flag_prefix: str, skip: Iterable[str] = ()) -> None:
    defaults = cls()
    for f in fields(cls):
        if f.name in skip:
            continue
        default = getattr(defaults, f.name)
        kind = _parse_bool if isinstance(default, bool) else type(default)
        if kind not in (_parse_bool, int, float, str):
            continue  # tuples and the like are not flags
        group.add_argument(_flag(flag_prefix + f.name), dest=dest_prefix + f.name, type=kind, default=None,
                           metavar=type(default).__name__.upper(), help=f"default: {default}")


def add_flags(parser: argparse.ArgumentParser) -> None:
    """Every paper parameter and every core config field as a flag; ``None`` means the default."""
    run = parser.add_argument_group("run")
    run.add_argument("--m", type=int, default=100, help="number of Voronoi generators (default: 100)")
    run.add_argument("--seed", type=int, default=0, help="seed of the agent, world and evaluation (default: 0)")
    run.add_argument("--steps", type=int, default=PAPER_STEPS, help=f"frames to train (default: {PAPER_STEPS:,})")
    run.add_argument("--discretiser", choices=(*DISCRETISERS, "both"), default="random",
                     help="how the generators are chosen: the paper's random pick, k-means, or both (grid)")
    course = run.add_mutually_exclusive_group()
    course.add_argument("--course", default=None, help="course YAML file (default: sail_sim's default course)")
    course.add_argument("--lake", type=int, default=None, metavar="SEED",
                        help="sail the generated lake of this seed (the first draw the scripted teacher sails "
                             "cleanly in this world; sail-lake SEED writes it)")
    course.add_argument("--train-lakes", default=None, metavar="SEEDS",
                        help="sail the generated lakes of these seeds in turn, --lake-every-steps frames each "
                             "(seeds and ranges: 0-99,120)")
    run.add_argument("--evaluate-lakes", default=None, metavar="SEEDS",
                     help="with --evaluate K: also K rounds on each of these generated lakes, pooled")
    run.add_argument("--learner", choices=LEARNERS, default=None,
                     help="the learner (sail_agent's preset of that name: its AgentConfig values, under the agent "
                          "flags given; a run other than the paper's is labelled with it); default: paper")
    _add_dataclass_flags(parser.add_argument_group("agent (sail_agent AgentConfig)"), AgentConfig, "agent.", "",
                         skip=_AGENT_OWN_FLAGS)
    _add_dataclass_flags(parser.add_argument_group("world (sail_sim WorldConfig)"), WorldConfig, "world.",
                         "world_", skip=("seed",))
    _add_dataclass_flags(parser.add_argument_group("perception (sail_perception PerceptionConfig)"),
                         PerceptionConfig, "perception.", "perception_", skip=("n_rays",))
    _add_dataclass_flags(parser.add_argument_group("teacher (sail_teleop AutopilotConfig)"),
                         autopilot_config_class(), "teacher.", "teacher_", skip=("seed",))
    trainer = parser.add_argument_group("trainer")
    trainer.add_argument("--wire-exact", action="store_true",
                         help="round ranges, state and reward to float32 as the ROS messages do")
    trainer.add_argument("--evaluate", type=int, default=None, metavar="K",
                         help="after training, K greedy rounds without updates from varied starts")
    trainer.add_argument("--teacher", dest="trainer.teacher_model", choices=TEACHER_MODELS, default=None,
                         help="who sails the teacher's boat: the scripted teacher, or its decisions typed by a "
                              "person's hands (sail_teleop's PersonTeacher: reaction times, held keys, slips); "
                              "default: autopilot")
    trainer.add_argument("--teacher-bag", dest="trainer.teacher_bag", default=None, metavar="BAG",
                         help="learn from the teacher recorded in this rosbag2 bag (its state, reward and applied "
                              "action per frame) instead of the scripted teacher; the robots are simulated")
    _add_dataclass_flags(trainer, TrainerConfig, "trainer.", "",
                         skip=("wire_exact", "evaluate_rounds", "boats", "teacher_boats", "teacher_bag",
                               "teacher_model"))


def parse_seeds(text: str) -> list[int]:
    """'1,3,10-12' -> [1, 3, 10, 11, 12]."""
    seeds = []
    for part in text.split(","):
        low, _, high = part.strip().partition("-")
        seeds += list(range(int(low), int(high or low) + 1))
    return seeds


def _section_values(args: argparse.Namespace, prefix: str) -> dict:
    return {k[len(prefix):]: v for k, v in vars(args).items() if k.startswith(prefix) and v is not None}


def config_from_args(args: argparse.Namespace, m: int, seed: int, discretiser: str) -> ExperimentConfig:
    """The run configuration from parsed flags, for one (m, seed, discretiser)."""
    world = WorldConfig(**{**learner_world(args.learner), **_section_values(args, "world."), "seed": seed})
    course = run_course(args, world)
    agent_values = _section_values(args, "agent.")
    if getattr(args, "trainer.teacher_model", None) == "person-model":
        agent_values.setdefault("reaction_steps", person_reaction_steps(world.frame_rate_hz))
    agent = AgentConfig.preset(args.learner or "paper", **{**agent_values, "m": m, "seed": seed,
                                                          "total_steps": args.steps, "discretiser": discretiser})
    perception = PerceptionConfig(**{**_section_values(args, "perception."), "n_rays": world.n_rays})
    teacher_cls = autopilot_config_class()
    teacher_values = _section_values(args, "teacher.")
    if "seed" in {f.name for f in fields(teacher_cls)}:
        teacher_values["seed"] = seed
    teacher = teacher_cls(**teacher_values)
    trainer_values = _section_values(args, "trainer.")
    if trainer_values.get("teacher_bag"):
        trainer_values["teacher_bag"] = str(Path(trainer_values["teacher_bag"]).resolve())
    if args.learner not in (None, "paper"):
        trainer_values.setdefault("label", args.learner)
    for name in ("train_lakes", "evaluate_lakes"):
        if getattr(args, name, None):
            trainer_values[name] = tuple(parse_seeds(getattr(args, name)))
    trainer = TrainerConfig(**trainer_values, wire_exact=bool(args.wire_exact),
                            evaluate_rounds=args.evaluate or 0, lake_seed=getattr(args, "lake", None))
    if trainer.train_lakes:
        course = lake_course(trainer.train_lakes[0], world).to_dict()
    return ExperimentConfig(agent=agent, world=world, perception=perception, teacher=teacher, course=course,
                            trainer=trainer)


def run_course(args: argparse.Namespace, world: WorldConfig) -> dict:
    """The course dict of the flags: ``--lake SEED``'s sailable lake in ``world``, ``--course FILE``'s, or the
    default course."""
    if getattr(args, "lake", None) is not None:
        return lake_course(args.lake, world).to_dict()
    return (Course.from_yaml(args.course) if args.course else default_course()).to_dict()


def lake_course(seed: int, world: WorldConfig) -> Course:
    """The generated lake of ``seed`` sailable in ``world`` (its physics and contact rule; its seed and restarts
    do not matter)."""
    return _lake_course(seed, replace(world, seed=0, restart_every_rounds=0))


@functools.lru_cache(maxsize=128)
def _lake_course(seed: int, world: WorldConfig) -> Course:
    """A lake's course, checked once per (seed, world) however many runs of a grid sail it (the check seeds its
    world by the lake seed, so the run's own seed does not matter)."""
    from sail_teleop.core import sailable_lake

    return sailable_lake(seed, world).course
