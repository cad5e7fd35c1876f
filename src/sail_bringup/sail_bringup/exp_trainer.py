"""The headless trainer: the paper's procedure on the cores the nodes use, in one process, no DDS.

Per frame, exactly the calls of the node graph (sim_node, perception_node, agent_node,
autopilot_node), in agent_node's order:

    obs      = world.observe()                          # sim_node publishes frame t
    x        = perception.state(ranges, ranges, wind)    # perception_node, per boat
    applied  = action_of_yaw_rate(obs.applied_yaw_rate)  # agent_node reads it from odom
    decision = agent.step(x, rewards, applied)           # agent_node: r_{t-1}, s_t -> a_t
    world.set_anchored(...)                              # agent_node's set_anchored calls, before the step
    teacher  = autopilot.act(obs, teacher)               # autopilot_node
    result   = world.step(yaw rates)                     # sim_node advances; result.reward is r_t

The rewards of frame 0 are 0, as sim_node publishes them. ``action_of_yaw_rate`` and
``yaw_rate_of_action`` are pure functions of a handful of distinct values here, so their
results are memoised per distinct input (the cores are still what computes them).
Anchoring depends on the phase alone, so it is re-applied only when the phase changes.

Wire-exact mode rounds what the messages round: LaserScan ranges to float32 (perception
then returns the state rounded to float32, as Float32MultiArray carries it), the reward
to float32 (std_msgs/Float32); yaw rates (Twist, Odometry) and the apparent wind
(Vector3) stay float64.

Resume: ``run_state.pkl`` beside the agent checkpoint holds everything a run needs to go
on bit for bit: the World and Autopilot objects, the agent's own checkpoint bytes (its
official format, restored with ``SharedAgent.load``), the trainer's counters and the last
rewards. It is one file, written atomically (temp, fsync, rename, fsync dir), with a
format name, a version and a SHA-256 of the payload; a corrupt, foreign or mismatched
file is refused with ``RunStateError``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
import hashlib
import json
import math
import os
from pathlib import Path
import pickle
import tempfile
import time

import numba
import numpy as np
from sail_agent.core import Phase, SharedAgent, action_of_yaw_rate, yaw_rate_of_action
from sail_agent.core.checkpoint import write_atomic
from sail_perception.core import NearnessFourier
from sail_sim.core import MIN_START_CLEARANCE_M, World

from sail_bringup.exp_config import ExperimentConfig

RUN_STATE_FORMAT = "sail_bringup.run_state"
RUN_STATE_VERSION = 1
RUN_STATE_MAGIC = b"SAILRUNSTATE\n"
CHECKPOINT_NAME = "checkpoint.npz"
RUN_STATE_NAME = "run_state.pkl"
CSV_NAME = "summed_reward.csv"
SUMMARY_NAME = "summary.json"
TRACKS_NAME = "tracks.npz"
PROGRESS_EVERY_STEPS = 10_000
PAPER_TEACHER_ROUND_STEPS = (1424.8, 36.1)

# counts rows (per boat)
C_TARGETS, C_ROUNDS, C_CONTACTS, C_STALLS = range(4)


class RunStateError(RuntimeError):
    """A resume file that cannot be used; the message names the file and the problem."""


@numba.njit(cache=True)
def _tally(target_reached, round_complete, boundary_contact, stall, counts):
    """Add a frame's events to counts (4, B); True when some boat completed a round."""
    any_round = False
    for b in range(target_reached.shape[0]):
        if target_reached[b]:
            counts[C_TARGETS, b] += 1
        if round_complete[b]:
            counts[C_ROUNDS, b] += 1
            any_round = True
        if boundary_contact[b]:
            counts[C_CONTACTS, b] += 1
        if stall[b]:
            counts[C_STALLS, b] += 1
    return any_round


def make_autopilot(config: ExperimentConfig, course):
    """The scripted teacher (sail_teleop core), as autopilot_node builds it."""
    from sail_teleop.core import Autopilot

    return Autopilot(course, config.world, config.teacher)


class FrameLoop:
    """World, perception, agent and teacher stepped together, frame by frame (see the module docstring)."""

    def __init__(self, config: ExperimentConfig, world: World, agent: SharedAgent, autopilot,
                 rewards: np.ndarray | None = None):
        self.config = config
        self.world = world
        self.agent = agent
        self.autopilot = autopilot
        self.perception = NearnessFourier(config.perception)
        boats = config.trainer.boats
        self.teacher = boats.index(config.trainer.teacher_boats[0])
        self.n_boats = len(boats)
        self.rewards = np.zeros(self.n_boats) if rewards is None else np.array(rewards, dtype=np.float64)
        self.counts = np.zeros((4, self.n_boats), dtype=np.int64)
        self.round_log: list[tuple[int, int, int]] = []  # (frame after the step, boat, contacts so far)
        self.frame = 0  # frames stepped by this loop
        self.anchoring_known = False
        self._applied_of_rates: dict[bytes, np.ndarray] = {}
        self._rates_of_actions: dict[bytes, np.ndarray] = {}

    def _applied(self, yaw_rates: np.ndarray) -> np.ndarray:
        key = yaw_rates.tobytes()
        applied = self._applied_of_rates.get(key)
        if applied is None:
            applied = np.asarray(action_of_yaw_rate(yaw_rates, self.config.trainer.turn_rate_radps), dtype=np.int64)
            applied.setflags(write=False)
            self._applied_of_rates[key] = applied
        return applied

    def _rates(self, actions: np.ndarray) -> np.ndarray:
        key = actions.tobytes()
        rates = self._rates_of_actions.get(key)
        if rates is None:
            rates = yaw_rate_of_action(actions, self.config.trainer.turn_rate_radps)
            rates.setflags(write=False)
            self._rates_of_actions[key] = rates
        return rates

    def apply_anchoring(self, wanted: np.ndarray) -> None:
        """set_anchored for every boat whose anchoring differs from what the decision wants."""
        current = self.world.anchored
        for b in np.flatnonzero(current != wanted):
            self.world.set_anchored(int(b), bool(wanted[b]))
        self.anchoring_known = True

    def run(self, n_frames: int, track: np.ndarray | None = None, track_every: int = 1,
            stop_when_all_rounds: bool = False) -> int:
        """Step ``n_frames`` frames (fewer if ``stop_when_all_rounds`` and every boat has completed a
        round); keep every ``track_every``-th pose in ``track`` (T, B, 3) if given. Returns frames stepped."""
        world, agent, autopilot, teacher = self.world, self.agent, self.autopilot, self.teacher
        observe, step_world, agent_step, act = world.observe, world.step, agent.step, autopilot.act
        state = self.perception.state
        applied_of, rates_of = self._applied, self._rates
        wire = self.config.trainer.wire_exact
        f32 = np.float32
        counts = self.counts
        rewards = self.rewards
        n_track = 0 if track is None else track.shape[0]
        kept = 0
        for k in range(n_frames):
            obs = observe()
            if wire:
                x = state(obs.target_ranges.astype(f32), obs.boundary_ranges.astype(f32), obs.apparent_wind_body,
                          dtype=f32)
                rewards = rewards.astype(f32)
            else:
                x = state(obs.target_ranges, obs.boundary_ranges, obs.apparent_wind_body)
            decision = agent_step(x, rewards, applied_of(obs.applied_yaw_rate_radps))
            if decision.phase_change is not None or not self.anchoring_known:
                self.apply_anchoring(decision.anchored)
            actions = decision.actions  # a fresh array: the teacher's entry is replaced by its command
            actions[teacher] = act(obs, teacher)
            result = step_world(rates_of(actions))
            rewards = result.reward
            if kept < n_track and k % track_every == 0:
                track[kept] = obs.pose
                kept += 1
            if _tally(result.target_reached, result.round_complete, result.boundary_contact, result.stall, counts):
                for b in np.flatnonzero(result.round_complete):
                    self.round_log.append((self.frame + k + 1, int(b), int(counts[C_CONTACTS, b])))
                if stop_when_all_rounds and np.all(counts[C_ROUNDS] > 0):
                    self.rewards = rewards
                    self.frame += k + 1
                    return k + 1
        self.rewards = rewards
        self.frame += n_frames
        return n_frames


def _agent_checkpoint_bytes(agent: SharedAgent, folder: Path) -> bytes:
    fd, tmp = tempfile.mkstemp(prefix=".agent.", suffix=".npz", dir=folder)
    os.close(fd)
    try:
        agent.save(tmp)
        return Path(tmp).read_bytes()
    finally:
        Path(tmp).unlink(missing_ok=True)


def _agent_from_bytes(data: bytes, config: ExperimentConfig, folder: Path, state_size: int) -> SharedAgent:
    fd, tmp = tempfile.mkstemp(prefix=".agent.", suffix=".npz", dir=folder)
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        return SharedAgent.load(tmp, config.agent, config.trainer.boats, config.trainer.teacher_boats, state_size)
    finally:
        Path(tmp).unlink(missing_ok=True)


@dataclass
class TrainingOutcome:
    status: str  # "trained" or "interrupted"
    step: int
    total_steps: int


class Trainer:
    """One run: training with checkpoints and resume, then the run folder's files, then evaluation."""

    def __init__(self, config: ExperimentConfig, folder: str | os.PathLike):
        self.config = config
        self.folder = Path(folder)
        self.course = config.make_course()
        t = config.trainer
        self.state_size = NearnessFourier(config.perception).state_size
        n_track = -(-t.track_last_steps // t.track_every_steps) if t.track_last_steps else 0
        self.track = np.full((n_track, len(t.boats), 3), np.nan)
        self.wall_time_s = 0.0
        self.resumed_from_step: int | None = None
        state_path = self.folder / RUN_STATE_NAME
        if state_path.exists():
            self._load_state(state_path)
        else:
            world = World(config.world, self.course, t.boats)
            agent = SharedAgent(config.agent, t.boats, t.teacher_boats, self.state_size)
            self.loop = FrameLoop(config, world, agent, make_autopilot(config, self.course))

    @property
    def step(self) -> int:
        return self.loop.agent.step_count

    # --- resume file ------------------------------------------------------------------------

    def save_state(self) -> None:
        """Write run_state.pkl (world, teacher, agent, counters) atomically, with a SHA-256."""
        loop = self.loop
        payload = pickle.dumps({
            "format": RUN_STATE_FORMAT, "version": RUN_STATE_VERSION, "config": self.config.as_dict(),
            "step": loop.agent.step_count, "world": loop.world, "autopilot": loop.autopilot,
            "agent_checkpoint": _agent_checkpoint_bytes(loop.agent, self.folder), "rewards": loop.rewards,
            "counts": loop.counts, "round_log": loop.round_log, "frame": loop.frame,
            "anchoring_known": loop.anchoring_known, "track": self.track, "wall_time_s": self.wall_time_s,
        }, protocol=pickle.HIGHEST_PROTOCOL)
        digest = hashlib.sha256(payload).hexdigest().encode()
        write_atomic(self.folder / RUN_STATE_NAME, RUN_STATE_MAGIC + digest + b"\n" + payload)

    def _load_state(self, path: Path) -> None:
        data = path.read_bytes()
        head = len(RUN_STATE_MAGIC)
        if not data.startswith(RUN_STATE_MAGIC):
            raise RunStateError(f"{path}: not a {RUN_STATE_FORMAT} file (wrong magic); delete it to start afresh")
        digest, payload = data[head:head + 64], data[head + 65:]
        if len(data) < head + 65 or hashlib.sha256(payload).hexdigest().encode() != digest:
            raise RunStateError(f"{path}: SHA-256 mismatch, the resume file is corrupt or truncated; "
                                "delete it to start the run afresh")
        try:
            state = pickle.loads(payload)
        except Exception as exc:  # any unpickling failure means an unusable file
            raise RunStateError(f"{path}: cannot be read ({exc}); delete it to start afresh") from exc
        if state.get("format") != RUN_STATE_FORMAT or state.get("version") != RUN_STATE_VERSION:
            raise RunStateError(f"{path}: format {state.get('format')!r} version {state.get('version')!r}, "
                                f"this code reads {RUN_STATE_FORMAT!r} version {RUN_STATE_VERSION}")
        saved = ExperimentConfig.from_dict(state["config"])
        differences = self.config.training_differences(saved)
        if differences:
            raise RunStateError(f"{path}: the interrupted run was configured differently: "
                                + "; ".join(differences) + " (use another --out, or delete the run folder)")
        agent = _agent_from_bytes(state["agent_checkpoint"], self.config, self.folder, self.state_size)
        if agent.step_count != state["step"]:
            raise RunStateError(f"{path}: agent at step {agent.step_count}, run state at {state['step']}")
        loop = FrameLoop(self.config, state["world"], agent, state["autopilot"], state["rewards"])
        loop.counts[:] = state["counts"]
        loop.round_log = list(state["round_log"])
        loop.frame = state["frame"]
        loop.anchoring_known = state["anchoring_known"]
        self.loop = loop
        if state["track"].shape == self.track.shape:
            self.track[:] = state["track"]
        self.wall_time_s = float(state["wall_time_s"])
        self.resumed_from_step = agent.step_count

    # --- training ---------------------------------------------------------------------------

    def train(self, progress=None, should_stop=None) -> TrainingOutcome:
        """Train up to total_steps frames; ``progress(step, total)`` after every chunk; when
        ``should_stop(step)`` turns true, save the resume file and return 'interrupted'."""
        self.folder.mkdir(parents=True, exist_ok=True)
        t = self.config.trainer
        total = self.config.agent.total_steps
        track_start = total - t.track_last_steps
        every = t.track_every_steps
        started = time.perf_counter()
        wall_before = self.wall_time_s
        while self.step < total:
            step = self.step
            bounds = [total, (step // PROGRESS_EVERY_STEPS + 1) * PROGRESS_EVERY_STEPS,
                      (step // t.checkpoint_every_steps + 1) * t.checkpoint_every_steps]
            if step < track_start:
                bounds.append(track_start)
            n = min(bounds) - step
            if step < track_start:
                self.loop.run(n)
            else:
                # keep the poses of frames track_start, track_start + every, ...: skip to the next one
                offset = step - track_start
                first = -(-offset // every)
                skip = min(n, first * every - offset)
                if skip:
                    self.loop.run(skip)
                if n > skip:
                    self.loop.run(n - skip, track=self.track[first:], track_every=every)
            self.wall_time_s = wall_before + time.perf_counter() - started
            if progress is not None:
                progress(self.step, total)
            if self.step < total and self.step % t.checkpoint_every_steps == 0:
                self.save_state()
            if self.step < total and should_stop is not None and should_stop(self.step):
                self.save_state()
                return TrainingOutcome("interrupted", self.step, total)
        self.wall_time_s = wall_before + time.perf_counter() - started
        return TrainingOutcome("trained", self.step, total)

    # --- the run folder ---------------------------------------------------------------------

    def write_results(self) -> dict:
        """Checkpoint, CSV, tracks and summary.json (written last: it marks the run trained);
        the resume file is removed."""
        agent = self.loop.agent
        agent.save(self.folder / CHECKPOINT_NAME)
        rows = agent.measurements.summed_reward
        csv = "step,summed_reward\n" + "".join(f"{int(s)},{v:.17g}\n" for s, v in rows)
        write_atomic(self.folder / CSV_NAME, csv.encode())
        t = self.config.trainer
        _write_npz(self.folder / TRACKS_NAME, training=self.track, boats=np.array(t.boats),
                   training_every_steps=t.track_every_steps,
                   training_first_step=max(0, self.config.agent.total_steps - t.track_last_steps))
        summary = self.summary(rows, None)
        write_atomic(self.folder / SUMMARY_NAME, json.dumps(summary, indent=2).encode())
        (self.folder / RUN_STATE_NAME).unlink(missing_ok=True)
        return summary

    def summary(self, rows: np.ndarray, evaluation: dict | None) -> dict:
        from scipy.stats import linregress

        c, loop = self.config, self.loop
        boats = c.trainer.boats
        regression = None
        if len(rows) >= 2:
            fit = linregress(rows[:, 0], rows[:, 1])
            regression = {"slope": float(fit.slope), "intercept": float(fit.intercept),
                          "rvalue": float(fit.rvalue), "stderr": float(fit.stderr), "windows": len(rows)}
        history = loop.agent.schedule.history
        boat_steps = self.step * len(boats)
        return {
            "run": c.run_name,
            "status": "trained",
            "config": c.as_dict(),
            "steps": self.step,
            "boat_steps": boat_steps,
            "regression": regression,
            "summed_reward": {"windows": len(rows), "every_steps": c.agent.measure_every_steps,
                              "total": float(rows[:, 1].sum()) if len(rows) else 0.0},
            "per_boat": {name: {"targets": int(loop.counts[C_TARGETS, b]), "rounds": int(loop.counts[C_ROUNDS, b]),
                                "boundary_contacts": int(loop.counts[C_CONTACTS, b]),
                                "stalls": int(loop.counts[C_STALLS, b])} for b, name in enumerate(boats)},
            "teacher_round_steps": self.teacher_round_steps(),
            "paper_teacher_round_steps": {"mean": PAPER_TEACHER_ROUND_STEPS[0], "std": PAPER_TEACHER_ROUND_STEPS[1]},
            "phases": [{"step": h.step, "from": h.previous.value, "to": h.phase.value, "reason": h.reason}
                       for h in history],
            "final_phase": loop.agent.phase.value,
            "wall_time_s": self.wall_time_s,
            "boat_steps_per_s": boat_steps / self.wall_time_s if self.wall_time_s > 0 else None,
            "resumed_from_step": self.resumed_from_step,
            "evaluation": evaluation,
            "files": {"csv": CSV_NAME, "checkpoint": CHECKPOINT_NAME, "tracks": TRACKS_NAME},
        }

    def teacher_round_steps(self) -> dict:
        """Frames per teacher round during training, leaving out rounds an anchor phase interrupted."""
        teacher = self.loop.teacher
        ends = [frame for frame, boat, _ in self.loop.round_log if boat == teacher]
        anchors = []
        start = None
        for h in self.loop.agent.schedule.history:
            if h.phase is Phase.ANCHOR:
                start = h.step
            elif start is not None:
                anchors.append((start, h.step))
                start = None
        if start is not None:
            anchors.append((start, math.inf))
        durations = []
        for begin, end in zip([0, *ends[:-1]], ends, strict=True):
            if not any(a < end and begin < b for a, b in anchors):
                durations.append(end - begin)
        d = np.array(durations, dtype=np.float64)
        return {"rounds": len(d), "mean": float(d.mean()) if len(d) else None,
                "std": float(d.std(ddof=1)) if len(d) > 1 else None}


def _write_npz(path: Path, **arrays) -> None:
    import io

    buffer = io.BytesIO()
    np.savez(buffer, **arrays)
    write_atomic(path, buffer.getvalue())


def attach_evaluation(folder: str | os.PathLike, evaluation: dict) -> dict:
    """Put an evaluation into a trained run's summary.json (and its first round's track into tracks.npz)."""
    folder = Path(folder)
    evaluation = dict(evaluation)
    track = evaluation.pop("_track", None)
    if track is not None:
        with np.load(folder / TRACKS_NAME) as npz:
            arrays = {name: npz[name] for name in npz.files}
        arrays["evaluation"] = track
        arrays["evaluation_every_steps"] = evaluation["track_every_steps"]
        _write_npz(folder / TRACKS_NAME, **arrays)
    summary = json.loads((folder / SUMMARY_NAME).read_text())
    summary["evaluation"] = evaluation
    summary["config"]["trainer"].update(evaluation["settings"])
    write_atomic(folder / SUMMARY_NAME, json.dumps(summary, indent=2).encode())
    return summary


def evaluate_run(config: ExperimentConfig, folder: str | os.PathLike, rounds: int) -> dict:
    """K greedy rounds (no updates) with a trained run's final checkpoint, from varied starts; every boat
    sails one round per evaluation round. A round succeeds when the boat completes it without touching
    the boundary; it fails after evaluate_max_steps frames."""
    c, t = config, config.trainer
    folder = Path(folder)
    course = c.make_course()
    state_size = NearnessFourier(c.perception).state_size
    agent = SharedAgent.load(folder / CHECKPOINT_NAME, replace(c.agent, evaluate=True), t.boats, t.teacher_boats,
                             state_size)
    world = World(c.world, course, t.boats)
    loop = FrameLoop(c, world, agent, make_autopilot(c, course))
    rng = np.random.default_rng([c.agent.seed, 0x5A11E7A1])
    n = len(t.boats)
    records = []
    first_track = np.full((-(-t.evaluate_max_steps // t.track_every_steps), n, 3), np.nan)
    started = time.perf_counter()
    for k in range(rounds):
        world.reset_boats(np.ones(n, dtype=bool))
        starts = varied_starts(c, course, rng)
        for b in range(n):
            world.place_boat(b, *starts[b])
        loop.autopilot = make_autopilot(c, course)
        loop.rewards = np.zeros(n)
        loop.counts[:] = 0
        loop.round_log = []
        begin = loop.frame
        loop.run(t.evaluate_max_steps, track=first_track if k == 0 else None, track_every=t.track_every_steps,
                 stop_when_all_rounds=True)
        first_round = {}
        for frame, boat, contacts in loop.round_log:
            first_round.setdefault(boat, (frame - begin, contacts))
        for b, name in enumerate(t.boats):
            done = b in first_round
            steps, contacts = first_round.get(b, (None, int(loop.counts[C_CONTACTS, b])))
            records.append({"round": k, "boat": name, "completed": done, "steps": steps,
                            "boundary_contacts": contacts, "success": done and contacts == 0,
                            "start": [float(v) for v in starts[b]]})

    def rates(mine: list[dict]) -> dict:
        steps = [r["steps"] for r in mine if r["completed"]]
        return {
            "rounds": len(mine),
            "success_rate": sum(r["success"] for r in mine) / len(mine) if mine else None,
            "completion_rate": sum(r["completed"] for r in mine) / len(mine) if mine else None,
            "mean_steps_per_round": float(np.mean(steps)) if steps else None,
            "mean_boundary_contacts": float(np.mean([r["boundary_contacts"] for r in mine])) if mine else None,
        }

    settings = {name: getattr(t, name) for name in ("evaluate_rounds", "evaluate_max_steps",
                                                      "evaluate_start_jitter_m", "evaluate_heading_jitter_deg")}
    settings["evaluate_rounds"] = rounds
    return {
        "rounds": rounds, "settings": settings, "wall_time_s": time.perf_counter() - started,
        "per_boat": {name: {"role": "teacher" if name in t.teacher_boats else "robot",
                            **rates([r for r in records if r["boat"] == name])} for name in t.boats},
        "robots": rates([r for r in records if r["boat"] not in t.teacher_boats]),
        "teacher": rates([r for r in records if r["boat"] in t.teacher_boats]),
        "records": records, "track_every_steps": t.track_every_steps, "_track": first_track,
    }


def varied_starts(config: ExperimentConfig, course, rng: np.random.Generator) -> np.ndarray:
    """(B, 3) start poses: each boat's course start moved uniformly within a disc and turned within
    +- the heading jitter, kept inside the area, clear of the boundary and outside every target."""
    t = config.trainer
    out = np.empty((len(t.boats), 3))
    for b in range(len(t.boats)):
        x0, y0, yaw0 = course.starts[b % len(course.starts)]
        x, y, yaw = x0, y0, yaw0
        for _ in range(1000):
            r = t.evaluate_start_jitter_m * math.sqrt(rng.random())
            a = 2.0 * math.pi * rng.random()
            xy = np.array([[x0 + r * math.cos(a), y0 + r * math.sin(a)]])
            heading = yaw0 + math.radians(t.evaluate_heading_jitter_deg) * (2.0 * rng.random() - 1.0)
            if (course.inside_area(xy)[0] and course.distance_to_boundary(xy)[0] >= MIN_START_CLEARANCE_M
                    and not any(course.inside_target(i, xy)[0] for i in range(len(course.targets)))):
                x, y, yaw = xy[0, 0], xy[0, 1], heading
                break
        out[b] = (x, y, yaw)
    return out
