"""``make demo``: the whole sailing graph, run for a bounded number of frames, with a run folder.

Starts ``sim_node`` (lockstep), one ``perception_node`` per boat, ``agent_node`` and the scripted
teacher ``autopilot_node`` (or, with ``--teacher keyboard``, realtime mode with ``keyboard_node``
in this terminal, ``teleop_node`` and ``web_console_node``, whose URL it prints), composed in this
process on one executor (default) or each as its own process (``--processes``, the executables
``ros2 run`` runs). A progress line
every few seconds gives frames/s, the schedule phase, rounds and boundary contacts per boat and
the last summed reward. At the end (the frame budget, the schedule's end, or Ctrl-C) it writes
the run folder: the agent checkpoint, ``scene.png`` (the boats' tracks on the course),
``summed_reward.csv`` and ``summed_reward.png``; no process is left behind.

By default (``--learner bc_takeover``) the robots first learn headless from the scripted teacher, which
also takes over a robot in trouble while its own boat is anchored (``sail-experiment``'s trainer,
``--train-steps`` frames, a progress bar), then the graph runs
with the robots acting greedily from that checkpoint, so the demo shows robots that sail.
``--learner paper`` learns in the graph instead, as the paper did (the robots do not learn to
sail in a demo's few thousand frames). ``--checkpoint FILE --evaluate`` starts the agent from a
checkpoint (for example one written by ``sail-experiment``) with the robots acting greedily.
``--lake SEED`` sails a generated lake (sail_teleop's ``sailable_lake`` in the demo's world), written into
the run folder as ``lake.yaml`` and read from there like ``--course FILE``. ``--record-bag FOLDER``
records the session's topics into a rosbag2 bag (``bag_recorder_node`` on the runner's executor, made
before the graph).

``--hardware-replay [FILE]`` runs a real boat's graph instead of the sim: ``boat.launch.xml`` with
``nmea_node`` replaying the NMEA 0183 log FILE at its recorded pace on the log's own clock (``/clock``),
and the agent acting for the boat greedily from a checkpoint (``--checkpoint``, else trained headless
first as above). Without FILE it writes a scripted round's noisy log first (``sail_bringup.nmea_log``).
The log's fixes need its course's datum: ``--course`` (YAML with a datum, or GeoJSON), else the default
course about ``nmea_log``'s datum. The replay ends with the log; the run folder's rewards and rounds are
the referee's.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
import csv
from dataclasses import fields, replace
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time

import rclpy
from rclpy.context import Context
from rclpy.experimental import EventsExecutor
from rclpy.signals import SignalHandlerOptions
from sail_agent.core import LEARNERS, WORLD_FIELDS, AgentConfig, CheckpointError, SharedAgent
from sail_common.domain import claim_domain
from sail_common.qos import LATCHED
from std_msgs.msg import String

from sail_bringup.exp_config import ExperimentConfig, TrainerConfig, learner_world
from sail_bringup.graph import InProcessGraph, NodeSpec, ProcessGraph, parameter_list, venv_prefix
from sail_bringup.monitor import Monitor, ReplayMonitor
from sail_bringup.scenario import (
    BOAT_LAUNCH_FILE,
    HUMAN_TEACHERS,
    TEACHERS,
    GraphConfig,
    ReplayConfig,
    boat_specs,
    graph_specs,
)

DEFAULT_FRAMES = 24_000  # the first round, ten teaching rounds and the start of anchor mode
DEFAULT_LEARNER = "bc_takeover"  # the learner variant that sails any lake (sail_bringup README, learners)
DEFAULT_TRAIN_STEPS = 600_000  # frames in which bc_takeover learns the default course on seeds 0-2 (its README)
DEFAULT_MEASURE_EVERY = 1_000  # frames per summed-reward row
REPLAY_MEASURE_EVERY = 100  # a replay's frames (odoms) per summed-reward row: 10 s of a 10 Hz GNSS
# A person teaches the first round and this many more before the robots are released (realtime, about 40 s a
# round: about 4 minutes at the keys); then the robots sail on their own to the end of the run. The paper's schedule
# (ten teaching rounds, 500,000 anchored frames, again and again) stays a matter of --teach-rounds and --anchor-steps.
PERSON_TEACH_ROUNDS = 5
# A network learner taught by a person learns in realtime, where a frame leaves the agent 25 ms: one update every
# other frame (a twentieth of that budget) instead of its preset's every 16th, so that the few minutes of teaching
# and the robots' first minutes alone give it as many updates as a headless run's schedule.
PERSON_TRAIN_EVERY_STEPS = 2


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    p = argparse.ArgumentParser(prog="sail-demo", description=__doc__.split("\n\n")[0])
    p.add_argument("--frames", type=int, default=DEFAULT_FRAMES, help="frames to run (default %(default)s)")
    p.add_argument("--out", type=Path, default=None, help="run folder (default runs/demo-<time>)")
    p.add_argument("--processes", action="store_true", help="one process per node instead of one executor")
    p.add_argument("--teacher", choices=TEACHERS, default="autopilot", help="who teaches (default %(default)s)")
    p.add_argument("--m", type=int, default=100, help="number of discrete states (default %(default)s)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--discretiser", choices=("random", "kmeans"), default="random")
    add_schedule_flags(p)
    p.add_argument("--train-steps", type=int, default=DEFAULT_TRAIN_STEPS,
                   help="frames of headless training before the graph (default %(default)s)")
    p.add_argument("--checkpoint", type=Path, default=None, help="start the agent from this checkpoint")
    p.add_argument("--evaluate", action="store_true", help="robots act greedily without learning (needs --checkpoint)")
    p.add_argument("--progress-every", type=float, default=3.0, help="seconds between progress lines")
    course = p.add_mutually_exclusive_group()
    course.add_argument("--course", default="", help="course YAML file (default: the built-in course)")
    course.add_argument("--lake", type=int, default=None, metavar="SEED",
                        help="sail the generated lake of this seed (sail-lake SEED), written into the run folder "
                             "as lake.yaml")
    p.add_argument("--contact-resets", action=argparse.BooleanOptionalAction, default=True,
                   help="a boat that touches the boundary restarts at its start (as the learners and the paper grid "
                        "in sail_bringup's README were run; the default), or with --no-contact-resets keeps its "
                        "place, where a lee shore can pin it")
    p.add_argument("--record-bag", type=Path, default=None, metavar="FOLDER",
                   help="record the session's topics into a new rosbag2 bag (ros2 bag info/play read it; "
                        "sail-experiment --teacher-bag learns from it)")
    p.add_argument("--bag-storage", choices=("mcap", "sqlite3"), default="mcap",
                   help="the bag's storage (default %(default)s)")
    p.add_argument("--hardware-replay", nargs="?", const="", default=None, metavar="FILE",
                   help=f"replay the NMEA 0183 log FILE through a real boat's graph ({BOAT_LAUNCH_FILE}) instead of "
                        "the sim, to its end; without FILE a scripted round's noisy log is written first")
    p.add_argument("--replay-rate", type=float, default=1.0,
                   help="the hardware replay's speed: 1 (the default) at the log's recorded pace, 4 four times faster")
    args = p.parse_args(argv)
    schedule_defaults(args)
    if args.measure_every is None:
        args.measure_every = DEFAULT_MEASURE_EVERY if args.hardware_replay is None else REPLAY_MEASURE_EVERY
    check_replay_args(p, args)
    if args.lake is not None and (args.lake < 0 or args.hardware_replay is not None):
        p.error("--lake: a seed >= 0, and not with --hardware-replay (a generated lake has no datum)")
    if args.record_bag is not None and args.record_bag.exists():
        p.error(f"--record-bag {args.record_bag}: exists already (a bag is written to a new folder)")
    if args.frames < 1 or args.train_steps < 1:
        p.error("--frames and --train-steps must be at least 1")
    if args.evaluate and args.checkpoint is None:
        p.error("--evaluate needs --checkpoint (a learned Q-table to act on)")
    if args.checkpoint is not None:
        try:
            SharedAgent.load(args.checkpoint)
        except (OSError, CheckpointError) as exc:
            p.error(f"--checkpoint {args.checkpoint}: {exc}")
    return args


def add_schedule_flags(p: argparse.ArgumentParser) -> None:
    """The learner and its schedule's counts."""
    p.add_argument("--learner", choices=LEARNERS, default=DEFAULT_LEARNER,
                   help="the learner; other than 'paper', with the scripted teacher, it learns headless first "
                        "(default %(default)s)")
    p.add_argument("--teach-rounds", type=int, default=None,
                   help=f"teaching rounds after the first (default 10, the paper's; {PERSON_TEACH_ROUNDS} with a "
                        "person at the keys)")
    p.add_argument("--anchor-steps", type=int, default=None,
                   help="frames the teacher stays anchored (default 500,000, the paper's; with a person at the keys "
                        "the rest of the run)")
    p.add_argument("--measure-every", type=int, default=None,
                   help=f"frames per summed-reward row (the paper: 10,000; default {DEFAULT_MEASURE_EVERY:,} for a "
                        f"short demo, {REPLAY_MEASURE_EVERY} frames judged in a hardware replay)")


def schedule_defaults(args: argparse.Namespace) -> None:
    """The paper's teaching rounds and anchored frames, or with a person at the keys PERSON_TEACH_ROUNDS and the
    robots on their own from then to the end of the run; counts given stay."""
    human = args.teacher in HUMAN_TEACHERS
    if args.teach_rounds is None:
        args.teach_rounds = PERSON_TEACH_ROUNDS if human else 10
    if args.anchor_steps is None:
        args.anchor_steps = max(args.frames, 500_000) if human else 500_000


def check_replay_args(p: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Refuse what a hardware replay cannot do: a log that is not there, a teacher, a course without a datum."""
    from sail_sim.core import Course, CourseError

    if args.hardware_replay is None:
        return
    if args.hardware_replay and not Path(args.hardware_replay).is_file():
        p.error(f"--hardware-replay {args.hardware_replay}: no such file (without FILE the demo writes a scripted "
                "round's log and replays it)")
    if args.teacher != "autopilot":
        p.error("--hardware-replay has no teacher: the boat sails the log")
    if not 0.01 <= args.replay_rate <= 1000.0:
        p.error(f"--replay-rate {args.replay_rate}: from 0.01 to 1000")
    if args.course:
        try:
            course = Course.from_yaml(args.course)
        except CourseError as exc:
            p.error(f"--course {args.course}: {exc}")
        if course.datum is None:
            p.error(f"--course {args.course}: no datum, which a replayed log's fixes need (a YAML course with a "
                    "datum, or GeoJSON)")


def checkpoint_settings(checkpoint: Path, run_dir: Path):
    """Copy ``checkpoint`` to the run folder's ``agent_checkpoint.npz`` (the original stays untouched); its config
    and the agent_node parameters (name, value) it sets: every setting but ``evaluate`` and the world's values
    (those are the world's: the agent checks the checkpoint against them)."""
    shown = SharedAgent.load(checkpoint)
    saved = shown.config
    shutil.copyfile(checkpoint, run_dir / "agent_checkpoint.npz")
    settings = {f.name: getattr(saved, f.name) for f in fields(saved)
                if f.name != "evaluate" and f.name not in WORLD_FIELDS}
    method = f"m = {saved.m}, {saved.discretiser} partition" if not saved.network else f"learner {saved.learner}"
    print(f"[demo] agent settings from {checkpoint}: {method}, seed {saved.seed}, step {shown.step_count:,}")
    return saved, tuple(settings.items())


def graph_config(args: argparse.Namespace, run_dir: Path) -> GraphConfig:
    checkpoint = run_dir / "agent_checkpoint.npz"
    cfg = replace(
        GraphConfig(),
        teacher=args.teacher, learner=args.learner, m=args.m, seed=args.seed, discretiser=args.discretiser,
        teach_rounds=args.teach_rounds, anchor_steps=args.anchor_steps,
        measure_every_steps=args.measure_every, checkpoint_path=str(checkpoint),
        evaluate=args.evaluate, course_file=args.course, contact_resets_to_start=args.contact_resets,
    )
    if args.record_bag is not None:  # frame 0 waits for the recorder to match every topic; frames keep its pace
        from sail_bringup.nodes.bag_recorder_node import PROGRESS_TOPIC, READY_TOPIC

        cfg = replace(cfg, sim_parameters=(("lockstep_start_after", [READY_TOPIC]),
                                           ("lockstep_paced_by", [PROGRESS_TOPIC])))
    if args.checkpoint is None:
        if args.teacher in HUMAN_TEACHERS and AgentConfig.preset(args.learner).network:
            cfg = replace(cfg, agent_parameters=(("train_every_steps", PERSON_TRAIN_EVERY_STEPS),))
        return cfg
    # The agent resumes only a checkpoint of its own configuration: take every setting from it.
    saved, settings = checkpoint_settings(args.checkpoint, run_dir)
    return replace(cfg, learner=saved.learner, m=saved.m, seed=saved.seed, discretiser=saved.discretiser, resume=True,
                   teach_rounds=saved.teach_rounds, anchor_steps=saved.anchor_steps,
                   total_steps=saved.total_steps, measure_every_steps=saved.measure_every_steps,
                   agent_parameters=settings)


class StopFlag:
    """Set by SIGINT/SIGTERM: the loop ends, then everything is shut down in order."""

    def __init__(self):
        self.set = False
        for s in (signal.SIGINT, signal.SIGTERM):
            signal.signal(s, self._handle)

    def _handle(self, signum, frame):  # signal handler signature
        self.set = True


def train_headless(args: argparse.Namespace, run_dir: Path) -> Path:
    """Train the learner variant headless from the scripted teacher; the checkpoint it wrote."""
    from sail_sim.core import Course, WorldConfig, default_course
    from tqdm import tqdm

    from sail_bringup.experiment import run_one

    course = (Course.from_yaml(args.course) if args.course else default_course()).to_dict()
    agent = AgentConfig.preset(args.learner, m=args.m, seed=args.seed, total_steps=args.train_steps)
    world = WorldConfig(**learner_world(args.learner), contact_resets_to_start=args.contact_resets, seed=args.seed)
    trainer = TrainerConfig(label=args.learner, lake_seed=args.lake)
    config = ExperimentConfig(agent=agent, world=world, course=course, trainer=trainer)
    print(f"[demo] the robots learn headless first: learner {args.learner}, {args.train_steps:,} frames")
    with tqdm(total=args.train_steps, unit="frame", desc="[demo] training", unit_scale=True) as bar:
        result = run_one(config, run_dir / "training", progress=lambda step, _total: bar.update(step - bar.n))
    return run_dir / "training" / result["run"] / "checkpoint.npz"


def write_lake(seed: int, contact_resets: bool, run_dir: Path) -> Path:
    """The sailable lake of ``seed`` in the demo's world, written to the run folder's ``lake.yaml``: the course
    file every node and the headless training read."""
    from sail_sim.core import WorldConfig
    from sail_teleop.core import sailable_lake

    from sail_bringup.lakes import write_lake_yaml

    lake = sailable_lake(seed, WorldConfig(contact_resets_to_start=contact_resets))
    path = write_lake_yaml(lake, run_dir / "lake.yaml")
    print(f"[demo] course: lake seed {seed} (draw {lake.attempt}, {len(lake.course.targets)} targets), {path}")
    return path


def new_run_dir(args: argparse.Namespace) -> Path:
    run_dir = args.out or Path("runs") / time.strftime("demo-%Y%m%d-%H%M%S")
    run_dir.mkdir(parents=True, exist_ok=True)
    return run_dir


def run(args: argparse.Namespace) -> int:
    if args.hardware_replay is not None:
        return run_replay(args)
    run_dir = new_run_dir(args)
    if args.lake is not None:
        args.course = str(write_lake(args.lake, args.contact_resets, run_dir).resolve())
    if args.checkpoint is None and args.learner != "paper" and args.teacher == "autopilot":
        args.checkpoint, args.evaluate = train_headless(args, run_dir), True
    cfg = graph_config(args, run_dir)
    specs = graph_specs(cfg)
    stop = StopFlag()
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    executor = EventsExecutor(context=context)
    monitor = Monitor(list(cfg.boats), cfg.teacher_boat, mode=cfg.mode, context=context)
    executor.add_node(monitor)
    recorder = start_recorder(args, cfg.boats, cfg.mode, context, executor)  # before the graph: it hears frame 0
    graph = processes = keyboard = None
    print(f"[demo] run folder {run_dir}; {len(specs)} nodes "
          f"({'one process each' if args.processes else 'one executor'}), {cfg.mode} mode, "
          f"teacher: {cfg.teacher}, m = {cfg.m}, {args.frames} frames")
    code = 0
    try:
        if args.processes:
            processes = ProcessGraph(specs, run_dir / "logs")
        else:
            graph = InProcessGraph(specs, context, executor)
        if cfg.teacher in HUMAN_TEACHERS:
            url = console_url(monitor, executor)
            print(f"[demo] the teacher's console: {url or 'not heard yet (its URL is in the web_console_node log)'}"
                  " (its arrow keys steer too)")
        if cfg.teacher == "keyboard":
            keyboard = start_keyboard(run_dir)
        code = supervise(args, monitor, executor, stop, processes, keyboard)
    finally:
        wait_for_world(monitor, executor)
        if keyboard is not None:
            stop_process(keyboard)
        if graph is not None:
            graph.destroy()
        if processes is not None:
            processes.stop()
        if recorder is not None:
            stop_recorder(recorder, executor, drain=processes is not None)
        write_outputs(run_dir, monitor, cfg)
        executor.remove_node(monitor)
        monitor.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)
    print(f"[demo] wrote {run_dir}: agent_checkpoint.npz, scene.png, summed_reward.csv, summed_reward.png")
    return code


def start_recorder(args: argparse.Namespace, boats: Sequence[str], mode: str, context: Context, executor):
    """bag_recorder_node on the runner's executor for ``--record-bag`` (None without it)."""
    if args.record_bag is None:
        return None
    from sail_bringup.nodes.bag_recorder_node import BagRecorderNode

    parameters = {"path": str(args.record_bag), "storage": args.bag_storage, "boats": list(boats), "mode": mode}
    recorder = BagRecorderNode(context=context, parameter_overrides=parameter_list(parameters))
    executor.add_node(recorder)
    print(f"[demo] recording the session to {args.record_bag} ({args.bag_storage})")
    return recorder


def stop_recorder(recorder, executor, drain: bool, idle_spins: int = 10) -> None:
    """Finish the bag; with ``drain`` (the nodes ran as processes, now stopped) first take the messages the
    recorder's queues still hold, until ``idle_spins`` spins add none. An in-process graph is not spun once
    destroyed (its queued callbacks would run on destroyed nodes), so its last frame's messages may be missing."""
    idle = 0 if drain else idle_spins
    while idle < idle_spins:
        before = recorder.message_count
        executor.spin_once(timeout_sec=0.02)
        idle = idle + 1 if recorder.message_count == before else 0
    recorder.close()
    executor.remove_node(recorder)
    recorder.destroy_node()
    print(f"[demo] recorded {recorder.message_count:,} messages to {recorder.settings.path} "
          f"(ros2 bag info {recorder.settings.path})")


def supervise(args, monitor: Monitor, executor, stop: StopFlag, processes, keyboard) -> int:
    """Spin until the frame budget, the schedule's end, Ctrl-C, or a dead node."""
    started = time.monotonic()
    next_report = started + args.progress_every
    # Frame N on /clock means every controller has answered frame N-1: the agent has stepped N times.
    while not stop.set and monitor.frame < args.frames and monitor.phase != "done":
        executor.spin_once(timeout_sec=0.05)
        now = time.monotonic()
        if now >= next_report:
            print(monitor.progress_line(), flush=True)
            next_report = now + args.progress_every
        if processes is not None and processes.dead():
            print(f"[demo] error: node process ended: {processes.dead()}", file=sys.stderr)
            return 1
        if keyboard is not None and keyboard.poll() is not None:
            print("[demo] the keyboard teacher quit")
            break
    print(monitor.progress_line(), flush=True)
    elapsed = time.monotonic() - started
    print(f"[demo] {monitor.frame} frames in {elapsed:.1f} s ({monitor.frame / max(elapsed, 1e-9):.0f} frames/s)"
          + (" - interrupted" if stop.set else ""))
    for boat in monitor.boats:
        if boat != monitor.teacher_boat:
            print(clean_rounds_line(boat, monitor.rounds[boat], monitor.clean_rounds[boat]))
    return 0


def clean_rounds_line(boat: str, rounds: int, clean: int) -> str:
    """A boat's rounds, its clean rounds (without a boundary contact) and their share with its 95 % Wilson
    interval, for the demo's last lines."""
    from sail_bringup.exp_evaluate import wilson_interval

    interval = wilson_interval(clean, rounds)
    share = "-" if interval is None else \
        f"{clean / rounds:.0%} (95 % Wilson interval {interval[0]:.0%}-{interval[1]:.0%})"
    return f"[demo] {boat}: {rounds} rounds, {clean} clean, clean share {share}"


def wait_for_world(monitor: Monitor, executor, timeout_s: float = 5.0) -> None:
    """Let the monitor hear the world's description (latched) while the sim still runs: an early Ctrl-C
    may come before discovery matched it, and the scene is drawn from it."""
    deadline = time.monotonic() + timeout_s
    while monitor.world.description is None and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)


def console_url(monitor: Monitor, executor, timeout_s: float = 15.0) -> str | None:
    """The web console's URL as web_console_node publishes it (latched on ``~/url``), in either graph mode."""
    urls: list[str] = []
    subscription = monitor.create_subscription(String, "/sail_web_console/url", lambda m: urls.append(m.data), LATCHED)
    deadline = time.monotonic() + timeout_s
    while not urls and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
    monitor.destroy_subscription(subscription)
    return urls[0] if urls else None


def start_keyboard(run_dir: Path) -> subprocess.Popen:
    """keyboard_node in this terminal (it needs the terminal on stdin), as ros2 run would start it."""
    exe = venv_prefix() / "lib" / "sail_teleop" / "keyboard_node"
    print("[demo] teach with the arrow keys (left/right turn, space straight); Ctrl-C ends")
    return subprocess.Popen([str(exe)], stdin=sys.stdin, stdout=sys.stdout, stderr=open(run_dir / "keyboard.log", "wb"))


def stop_process(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def write_outputs(run_dir: Path, monitor: Monitor, cfg: GraphConfig) -> None:
    """The scene with the tracks, and the summed reward as CSV and plot.

    The rows come from the checkpoint the agent wrote on shutdown (every window it measured),
    not from what the monitor happened to hear, so the CSV is complete; the topic's rows stand
    in only when there is no checkpoint.
    """
    rows = monitor.summed_reward_rows
    try:
        rows = [tuple(r) for r in SharedAgent.load(cfg.checkpoint_path).measurements.summed_reward]
    except (OSError, CheckpointError) as exc:
        print(f"[demo] no agent checkpoint to read the measurements from ({exc}); using the topic's rows")
    write_run_files(run_dir, monitor, rows, cfg.measure_every_steps)


def write_run_files(run_dir: Path, monitor: Monitor, rows, window: int) -> None:
    """``scene.png`` from what the monitor saw, and the summed-reward ``rows`` (step, total per ``window``)."""
    monitor.render_scene(run_dir / "scene.png")
    with open(run_dir / "summed_reward.csv", "w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["step", "summed_reward"])
        w.writerows([int(step), float(total)] for step, total in rows)
    plot_summed_reward(rows, run_dir / "summed_reward.png", window)


def plot_summed_reward(rows, path: Path, window: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4.5), dpi=100)
    if rows:
        steps, totals = zip(*rows, strict=True)
        ax.plot(steps, totals, marker="o", ms=3)
    else:
        ax.text(0.5, 0.5, "no complete measurement window yet", ha="center", transform=ax.transAxes)
    ax.set_xlabel("step (frames)")
    ax.set_ylabel(f"summed reward of all boats per {window:,} steps")
    ax.set_title("Summed reward during learning")
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


# --- a real boat's graph replaying a recorded NMEA log ----------------------------------------------------

BOAT_STREAMS = ("odom", "apparent_wind", "scan/target", "scan/boundary", "reward", "state", "cmd_vel")
GRAPH_START_TIMEOUT_S = 120.0  # the agent compiles its kernels (or loads numba's cache) before it subscribes
DRAIN_TIMEOUT_S = 5.0  # after the log's end, at most this long for the agent to answer its last frame


def run_replay(args: argparse.Namespace) -> int:
    """``--hardware-replay``: boat.launch.xml on a recorded log to its end, then the run folder."""
    run_dir = new_run_dir(args)
    log, course = replay_inputs(args, run_dir)
    if args.checkpoint is None:
        args.checkpoint = train_headless(args, run_dir)
    _, settings = checkpoint_settings(args.checkpoint, run_dir)
    specs = boat_specs(ReplayConfig(str(log), str(course), str(run_dir / "agent_checkpoint.npz"),
                                    replay_rate=args.replay_rate, contact_resets_to_start=args.contact_resets,
                                    agent_parameters=settings))
    [source] = [s for s in specs if s.executable == "nmea_node"]
    boat = source.namespace.strip("/")
    stop = StopFlag()
    context = Context()
    rclpy.init(context=context, signal_handler_options=SignalHandlerOptions.NO)
    executor = EventsExecutor(context=context)
    monitor = ReplayMonitor(boat, args.measure_every, f"{source.namespace}/{source.name}/replay_done",
                            [f"{s.namespace.rstrip('/')}/{s.name}/input_faults" for s in specs if s.name],
                            context=context)
    executor.add_node(monitor)
    recorder = start_recorder(args, [boat], "realtime", context, executor)
    print(f"[demo] run folder {run_dir}; {BOAT_LAUNCH_FILE}: {len(specs)} nodes "
          f"({'one process each' if args.processes else 'one executor'}) for boat {boat}, replaying {log}")
    graphs, codes, code = [], {}, 0
    started = time.monotonic()
    try:
        graphs.append(start_graph(args, [s for s in specs if s is not source], run_dir, context, executor))
        code = wait_for_boat_graph(monitor, executor, boat, graphs)
        if code == 0:  # the source last, once the graph listens: it hears the log from its first line
            graphs.append(start_graph(args, [source], run_dir, context, executor))
            code = supervise_replay(args, monitor, executor, stop, graphs)
    finally:
        wait_for_world(monitor, executor)
        for graph in reversed(graphs):
            codes.update(graph.stop() if isinstance(graph, ProcessGraph) else graph.destroy() or {})
        if recorder is not None:
            stop_recorder(recorder, executor, drain=args.processes)
        write_run_files(run_dir, monitor, monitor.summed_reward_rows, args.measure_every)
        executor.remove_node(monitor)
        monitor.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown(context=context)
    return replay_summary(monitor, run_dir, time.monotonic() - started, codes) or code


def replay_inputs(args: argparse.Namespace, run_dir: Path) -> tuple[Path, Path]:
    """The log to replay and its course with the datum: as given, or the scripted round's noisy log
    (sail_bringup.nmea_log) and the default course about that log's datum, written into the run folder."""
    from sail_sim.core import default_course
    import yaml

    from sail_bringup.nmea_log import DATUM, sail_round, write_log

    if args.hardware_replay:
        log = Path(args.hardware_replay)
    else:
        log = run_dir / "round.nmea"
        positions, garbage, n_lines = write_log(sail_round(), log)
        print(f"[demo] no log given: wrote {log}, a scripted round as a noisy 10 Hz NMEA log ({n_lines:,} lines, "
              f"{len(positions)} epochs, {garbage} garbage lines; sail_bringup.nmea_log)")
    if args.course:
        return log, Path(args.course)
    course = run_dir / "course.yaml"
    course.write_text(yaml.safe_dump(replace(default_course(), datum=DATUM).to_dict(), sort_keys=False))
    print(f"[demo] course: the default course about the datum {DATUM[0]} N, {DATUM[1]} E, the scripted log's "
          f"({course}; --course FILE for a log sailed elsewhere)")
    return log, course


def start_graph(args: argparse.Namespace, specs: list[NodeSpec], run_dir: Path, context: Context, executor):
    """``specs`` each as its own process (``--processes``) or on the runner's executor."""
    if args.processes:
        return ProcessGraph(specs, run_dir / "logs")
    return InProcessGraph(specs, context, executor)


def dead_nodes(graphs) -> list[str]:
    return [label for graph in graphs if isinstance(graph, ProcessGraph) for label in graph.dead()]


def wait_for_boat_graph(monitor: ReplayMonitor, executor, boat: str, graphs) -> int:
    """Spin until each of the boat's per-frame topics has a publisher and a subscriber other than the monitor (the
    nodes that read the world have configured from it); 1 with the topics still missing after the timeout."""
    def missing() -> list[str]:
        out = []
        for topic in (f"/{boat}/{leaf}" for leaf in BOAT_STREAMS):
            listeners = [i for i in monitor.get_subscriptions_info_by_topic(topic) if i.node_name != monitor.get_name()]
            if monitor.count_publishers(topic) == 0 or not listeners:
                out.append(topic)
        return out

    deadline = time.monotonic() + GRAPH_START_TIMEOUT_S
    while missing() and time.monotonic() < deadline and not dead_nodes(graphs):
        executor.spin_once(timeout_sec=0.05)
    if missing() or dead_nodes(graphs):
        print(f"[demo] error: the boat's graph did not come up: {missing() or ''} "
              f"{'(ended: ' + str(dead_nodes(graphs)) + ')' if dead_nodes(graphs) else ''}", file=sys.stderr)
        return 1
    return 0


def supervise_replay(args, monitor: ReplayMonitor, executor, stop: StopFlag, graphs) -> int:
    """Spin until the log is replayed and the agent has answered its last frame (or ``DRAIN_TIMEOUT_S`` after
    the log's end), Ctrl-C, or a dead node."""
    started = time.monotonic()
    next_report, drain_until = started + args.progress_every, None
    while not stop.set:
        executor.spin_once(timeout_sec=0.05)
        now = time.monotonic()
        if monitor.lines_replayed is not None:
            drain_until = drain_until or now + DRAIN_TIMEOUT_S
            if monitor.answered_last_frame or now >= drain_until:
                break
        if now >= next_report:
            print(monitor.progress_line(), flush=True)
            next_report = now + args.progress_every
        if dead_nodes(graphs):
            print(f"[demo] error: node process ended: {dead_nodes(graphs)}", file=sys.stderr)
            return 1
    print(monitor.progress_line(), flush=True)
    lines = "" if monitor.lines_replayed is None else f"{monitor.lines_replayed:,} lines, "
    print(f"[demo] replay {'interrupted' if stop.set else 'done'} after {time.monotonic() - started:.1f} s: "
          f"{lines}log time {monitor.clock_ns / 1e9:.1f} s (frame {monitor.frame:,})")
    return 0


def replay_summary(monitor: ReplayMonitor, run_dir: Path, elapsed_s: float, codes: dict[str, int]) -> int:
    """Print what the replay did, the nodes' faults and exit codes; 1 if a node process did not end cleanly."""
    boat = monitor.boats[0]
    print(f"[demo] {boat}: {monitor.judged:,} frames judged by the referee, {monitor.commands:,} commands from the "
          f"agent, {monitor.rudder_angles:,} rudder angles; {monitor.rounds[boat]} rounds "
          f"({monitor.clean_rounds[boat]} clean), {monitor.contacts[boat]} contacts; summed reward "
          f"{monitor.reward_total:,.0f} in {elapsed_s:.0f} s")
    for topic, counts in sorted(monitor.faults.items()):
        if counts:
            print(f"[demo] input faults of {topic.rsplit('/', 2)[-2]}: "
                  + ", ".join(f"{k} {v}" for k, v in sorted(counts.items())))
    unclean = {label: c for label, c in codes.items() if c != 0}
    if codes:
        print("[demo] node processes ended: " + ", ".join(f"{label} {c}" for label, c in codes.items())
              + (" (all cleanly)" if not unclean else ""))
    print(f"[demo] wrote {run_dir}: agent_checkpoint.npz, scene.png, summed_reward.csv, summed_reward.png")
    if unclean:
        print(f"[demo] error: node processes that did not end cleanly: {unclean} (logs in {run_dir / 'logs'})",
              file=sys.stderr)
        return 1
    return 0


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    domain = claim_domain()  # before rclpy reads the environment; the node processes inherit it
    print(f"[demo] ROS_DOMAIN_ID={domain} (set ROS_DOMAIN_ID to choose one), discovery on localhost")
    return run(args)


if __name__ == "__main__":
    sys.exit(main())
