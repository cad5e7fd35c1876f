"""Several runs of the headless trainer in one process, stepped together frame by frame.

``BatchLoop(loops)`` steps K ``FrameLoop``s (each its own world, teacher, agent, schedule and seed) as one
loop over K x B boats: every frame one call observes all worlds (``observe_runs_kernel``), one call computes
every boat's state (boats alike in all their world is, bit for bit, once: ``alike_rows``; in the paper's
steady wind every run's teacher sails the same rounds), one kernel (``learn_and_act_runs``) learns and
chooses for every run whose frame changes nothing but its Q-table and boats, one kernel sails every teacher
(``act_runs``, once for teachers alike), and one kernel steps every world (``step_runs_kernel``) and counts
the events. A run's frame that may change its schedule or close a
reward window (a teacher's target, the end of an anchor phase, every ``measure_every_steps`` frames), its
recording frames, and every frame of the network learners go through its own ``SharedAgent.step``, with the
same inputs as the run alone. Each run's numbers are those of the run alone, bit for bit: the per-boat
kernels are the ones a World, NearnessFourier and Autopilot call, its Generator is drawn in the same order
(a block of each frame's two uniforms per boat at a time; before a frame its agent takes itself, the
Generator is put back where the run alone would have it), and its nearest generator comes from the same
product of its own boats' states as ``np.matmul`` makes it alone: one compiled loop calls numpy's own
``cblas_dgemm`` for every run (``numpy_dgemm``; without it, or where numpy would not call it, np.matmul
per run). ``BatchTrainer`` runs K ``Trainer``s this way: each writes the files it
writes alone (resume files, checkpoints, CSV, tracks, summary.json), which only its wall time tells apart.

Runs share a batch when they differ only in their agent (m, seed, learner, discretiser) and their world's
seed (``batch_key``): one course, one world physics, perception and teacher. A run with a recorded teacher
(``--teacher-bag``) trains alone.
"""

from __future__ import annotations

import ctypes
import functools
import time

import numba
import numpy as np
from sail_agent.core import Phase
from sail_agent.core.kernels import (
    ACTION,
    CELL,
    MEMORY_ROWS,
    PHASE_ANCHOR,
    PHASE_DONE,
    PHASE_TEACH,
    PREV_ACTION,
    PREV_CELL,
    SCHEDULE_COLUMNS,
    learn_and_act_runs,
)
from sail_perception.core import kernels as perception_kernels
from sail_sim.core.kernels import (
    E_BOUNDARY,
    E_ROUND,
    E_STALL,
    E_TARGET,
    N_EVENTS,
    S_YAW_RATE,
    observe_runs_kernel,
    step_runs_kernel,
)
from sail_teleop.core.autopilot import M_HAS_LAST, M_SIDE, M_TARGET, SITUATION, act_runs

from sail_bringup.exp_config import ExperimentConfig
from sail_bringup.exp_loop import C_CONTACTS, C_ROUNDS, C_STALLS, C_TARGETS, FrameLoop

BLOCK_FRAMES = 1024  # frames of uniforms drawn from each run's Generator at a time
_PHASE_CODES = {Phase.TEACH: PHASE_TEACH, Phase.ANCHOR: PHASE_ANCHOR, Phase.DONE: PHASE_DONE}
_ROW_MAJOR, _NO_TRANS = 101, 111  # CBLAS enums
_DGEMM_SYMBOL = "scipy_cblas_dgemm64_"  # numpy's bundled OpenBLAS (64-bit integers, prefixed names)


def numpy_dgemm():
    """The ``cblas_dgemm`` that np.matmul calls for a product of two C-contiguous float64 matrices of more than
    one row and column (from the OpenBLAS loaded with numpy), as a ctypes function, or None when numpy is built
    otherwise or the routine does not give np.matmul's products bit for bit."""
    with open("/proc/self/maps") as maps:
        paths = {line.split()[-1] for line in maps if "openblas" in line and line.rstrip().endswith(".so")}
    for path in sorted(paths):
        function = getattr(ctypes.CDLL(path), _DGEMM_SYMBOL, None)
        if function is None:
            continue
        i32, i64, f64, ptr = ctypes.c_int, ctypes.c_int64, ctypes.c_double, ctypes.c_void_p
        dgemm = ctypes.CFUNCTYPE(None, i32, i32, i32, i64, i64, i64, f64, ptr, i64, ptr, i64, f64, ptr, i64)(
            ctypes.cast(function, ctypes.c_void_p).value)
        rng = np.random.default_rng(0)
        for rows, cols in ((3, 500), (2, 10), (5, 37)):
            a, b = rng.normal(size=(rows, 72)), rng.normal(size=(72, cols))
            c = np.empty((rows, cols))
            dgemm(_ROW_MAJOR, _NO_TRANS, _NO_TRANS, rows, cols, 72, 1.0, a.ctypes.data, 72, b.ctypes.data, cols, 0.0,
                  c.ctypes.data, cols)
            if not np.array_equal(c, a @ b):
                return None
        return dgemm
    return None


@functools.cache
def dots_kernel():
    """A compiled loop of np.matmul's products of every listed run (runs (n,), its boats' rows of ``x`` (N, D)
    against its generators_t (D, m), flat in ``generators_t`` from D * norm_offsets[r], into its dots), by
    ``numpy_dgemm``; None without it."""
    dgemm = numpy_dgemm()
    if dgemm is None:
        return None

    @numba.njit
    def dots_of_runs(runs, x, generators_t, norm_offsets, dots, dot_offsets):  # pragma: no cover - compiled
        d = x.shape[1]
        n_boats = x.shape[0] // (norm_offsets.shape[0] - 1)
        for r in runs:
            m = norm_offsets[r + 1] - norm_offsets[r]
            dgemm(_ROW_MAJOR, _NO_TRANS, _NO_TRANS, n_boats, m, d, 1.0, x[r * n_boats:].ctypes.data, d,
                  generators_t[d * norm_offsets[r]:].ctypes.data, m, 0.0, dots[dot_offsets[r]:].ctypes.data, m)

    return dots_of_runs


def batch_key(config: ExperimentConfig) -> str | None:
    """What runs sharing a batch must have in common (None: the run trains alone): everything but the agent,
    the seeds and the label."""
    t = config.trainer
    if t.teacher_bag or config.agent.takeover or t.train_lakes or config.world.restart_every_rounds or \
            t.teacher_model != "autopilot":
        return None
    d = config.as_dict()
    del d["agent"]
    d["world"].pop("seed")
    d["teacher"].pop("seed", None)
    d["trainer"].pop("label")
    return repr(sorted((k, sorted(v.items()) if isinstance(v, dict) else v) for k, v in d.items()))


@numba.njit(cache=True)
def alike_rows(state_bits, istate, wind_bits, row_class, unique):
    """The boats that are the same this frame, bit for bit, in all their world is (state, integer state and their
    run's true wind, the floats compared as their int64 bits): unique[:u] the first boat of each kind, and
    row_class[b] the position in unique of boat b's kind. Returns u. Runs of a grid differ in their agents only,
    so their teachers sail alike (and their robots wait alike at the start): such a boat is observed once."""
    boats_per_run = state_bits.shape[0] // wind_bits.shape[0]
    u = 0
    for b in range(state_bits.shape[0]):
        row_class[b] = -1
        for j in range(u):
            c = unique[j]
            if _same_row(state_bits, b, c) and _same_row(istate, b, c) and \
                    _same_row(wind_bits, b // boats_per_run, c // boats_per_run):
                row_class[b] = j
                break
        if row_class[b] < 0:
            unique[u] = b
            row_class[b] = u
            u += 1
    return u


@numba.njit(cache=True, inline="always")
def _same_row(a, i, j):
    for k in range(a.shape[1]):
        if a[i, k] != a[j, k]:
            return False
    return True


@numba.njit(cache=True)
def _applied_actions(state, turn_rate_radps, applied):
    """sail_agent's action_of_yaw_rate of every boat's applied yaw rate."""
    for b in range(state.shape[0]):
        steps = min(1.0, max(-1.0, np.rint(state[b, S_YAW_RATE] / turn_rate_radps)))
        applied[b] = 1 - np.int64(steps)


@numba.njit(cache=True)
def _step_runs(actions, turn_rate_radps, cmd, world, runs, counts, applied):
    """The rest of a frame once every boat has its action: sail_agent's yaw_rate_of_action of each, the worlds'
    step (``world`` is step_runs_kernel's first seven arguments but the commands), the events into the runs'
    counts (K, 4, B) and the applied action of each boat's new yaw rate (action_of_yaw_rate) for the next frame.
    Returns (the first boat whose command is not finite or -1, whether some boat completed a round)."""
    for b in range(actions.shape[0]):
        cmd[b] = turn_rate_radps * np.float64(1 - actions[b])
    state, istate, starts, polygons, offsets, physics = world
    bad = step_runs_kernel(state, istate, cmd, starts, polygons, offsets, physics, runs)
    if bad >= 0:
        return bad, False
    n_boats = counts.shape[2]
    events = runs[2]
    any_round = False
    for b in range(events.shape[1]):
        r, i = b // n_boats, b % n_boats
        if events[E_TARGET, b]:
            counts[r, C_TARGETS, i] += 1
        if events[E_ROUND, b]:
            counts[r, C_ROUNDS, i] += 1
            any_round = True
        if events[E_BOUNDARY, b]:
            counts[r, C_CONTACTS, i] += 1
        if events[E_STALL, b]:
            counts[r, C_STALLS, i] += 1
    _applied_actions(state, turn_rate_radps, applied)
    return -1, any_round


def check_batchable(loops: list[FrameLoop]) -> None:
    """ValueError unless the loops' runs may share a batch (``batch_key``) and none has a recorded teacher."""
    keys = {batch_key(loop.config) for loop in loops}
    if None in keys or len(keys) != 1 or any(loop.teacher_bag is not None for loop in loops):
        raise ValueError("runs of one batch must differ only in their agent and seeds, without a teacher bag")


class AgentStacks:
    """The tabular agents' per-frame arrays, stacked over runs: Q-tables, boats' memories and target counts
    (the agents' own arrays become views of these), and per block the rest (steps, schedules, draws)."""

    def __init__(self, loops: list[FrameLoop]):
        self.agents = [loop.agent for loop in loops]
        k, b = len(loops), loops[0].n_boats
        self.tabular = [not a.config.network and not a.config.evaluate for a in self.agents]
        sizes = np.array([a.config.m if tab else 0 for a, tab in zip(self.agents, self.tabular, strict=True)])
        self.q_offsets = np.concatenate([[0], np.cumsum(3 * sizes)]).astype(np.int64)
        self.dot_offsets = np.concatenate([[0], np.cumsum(b * sizes)]).astype(np.int64)
        self.norm_offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        self.q = np.zeros(self.q_offsets[-1])
        self.dots = np.zeros(self.dot_offsets[-1])
        self.generators_t = np.zeros(loops[0].perception.state_size * self.norm_offsets[-1])
        self.partitions = [None] * k  # the Discretiser whose generators are in a run's rows of generators_t
        self.norms = np.zeros(self.norm_offsets[-1])
        self.memory = np.zeros((k, MEMORY_ROWS, b), dtype=np.int64)
        self.targets = np.stack([a.targets for a in self.agents])
        self.dot_views, self.gt = [], [None] * k
        for r, agent in enumerate(self.agents):
            agent.targets = self.targets[r]
            if self.tabular[r]:
                self._bind(r, agent, sizes[r], b)
            else:
                self.dot_views.append(None)
        self.steps = np.zeros(k, dtype=np.int64)
        self.window_sums = np.zeros(k)
        self.schedules = np.zeros((k, SCHEDULE_COLUMNS), dtype=np.int64)
        self.settings = np.zeros((k, 6))
        self.roles = np.zeros((k, 4, b), dtype=np.bool_)
        self.fast = np.zeros(k, dtype=np.bool_)
        self.eventful = np.zeros(k, dtype=np.bool_)
        self.uniforms = np.zeros((BLOCK_FRAMES, k, b, 2))
        self.rng_states: list[tuple | None] = [None] * k
        self.matmuls: list = []
        self.fast_runs = np.zeros(0, dtype=np.int64)
        one_column = any(m == 1 for m, tab in zip(sizes, self.tabular, strict=True) if tab)
        self.dots_of_runs = dots_kernel() if b > 1 and not one_column else None  # else np.matmul calls gemv

    def _bind(self, r: int, agent, m: int, b: int) -> None:
        """Make run r's Q-table and boats' memory views of the stacks."""
        ls = agent.learner_step
        q = self.q[self.q_offsets[r]:self.q_offsets[r + 1]].reshape(m, 3)
        q[:] = ls.learner.q
        ls.learner.q = q
        self.memory[r] = ls.memory
        ls.memory = self.memory[r]
        ls.actions, ls.prev_cell, ls.prev_action = ls.memory[ACTION], ls.memory[PREV_CELL], ls.memory[PREV_ACTION]
        ls._cells = ls.memory[CELL]
        self.dot_views.append(self.dots[self.dot_offsets[r]:self.dot_offsets[r + 1]].reshape(b, m))

    def load(self, r: int) -> None:
        """Run r's step count, reward window and schedule (after its own step or a block)."""
        agent = self.agents[r]
        self.steps[r] = agent.step_count
        self.window_sums[r] = agent.summed_reward.window_sum
        s = agent.schedule
        c = agent.config
        self.schedules[r] = (_PHASE_CODES.get(s.phase, 0), s.phase_start_step, c.anchor_steps, c.total_steps,
                             c.measure_every_steps)

    def store(self, r: int) -> None:
        """Put run r's step count and reward window back into its agent."""
        agent = self.agents[r]
        agent.step_count = int(self.steps[r])
        agent.summed_reward.window_sum = float(self.window_sums[r])

    def begin_block(self, r: int, frames: int, anchoring_known: bool) -> None:
        """Whether run r's frames of this block may go through the kernel; if so its draws and constants."""
        agent = self.agents[r]
        self.load(r)
        ls = agent.learner_step
        self.fast[r] = self.tabular[r] and anchoring_known and ls.discretiser is not None and \
            agent.schedule.phase in _PHASE_CODES
        self.rng_states[r] = None
        if not self.fast[r]:
            return
        before = agent.rng.bit_generator.state
        self.uniforms[:frames, r] = agent.rng.random((frames, ls.memory.shape[1], 2))
        self.rng_states[r] = (before, agent.rng.bit_generator.state)
        self._constants(r)

    def _constants(self, r: int) -> None:
        ls = self.agents[r].learner_step
        phase = self.agents[r].phase
        roles = ls._roles[phase]
        self.roles[r] = (ls.is_teacher, roles[0], roles[1], roles[0])
        self.settings[r] = ls._settings
        d = ls.discretiser
        lo, hi = self.norm_offsets[r], self.norm_offsets[r + 1]
        self.norms[lo:hi] = d.generator_norms
        self.gt[r] = d.generators_t
        if self.partitions[r] is not d:
            self.partitions[r] = d
            self.generators_t[d.state_size * lo:d.state_size * hi] = d.generators_t.ravel()

    def before_own_step(self, r: int, frame: int) -> None:
        """Put run r's Generator where the run alone has it at this frame of the block, and its counters."""
        self.store(r)
        states = self.rng_states[r]
        if states is not None:
            rng = self.agents[r].rng
            rng.bit_generator.state = states[0]
            if frame:
                rng.random(frame * self.uniforms.shape[2] * 2)

    def after_own_step(self, r: int) -> None:
        self.load(r)
        if self.fast[r]:
            if self.agents[r].phase not in _PHASE_CODES:
                self.fast[r] = False
                self.matmuls = self._matmuls()
            else:
                self._constants(r)

    def _matmuls(self) -> list:
        """(run, its dots buffer) of every run whose frames go through the kernel."""
        self.fast_runs = np.flatnonzero(self.fast)
        return [(r, self.dot_views[r]) for r in self.fast_runs]

    def nearest_products(self, x: np.ndarray) -> None:
        """Every kernel run's products x . g_j of its boats' states (float64 (N, D), C-contiguous), as np.matmul
        makes them."""
        if self.dots_of_runs is not None:
            self.dots_of_runs(self.fast_runs, x, self.generators_t, self.norm_offsets, self.dots, self.dot_offsets)
            return
        b = x.shape[0] // len(self.agents)
        for r, dots in self.matmuls:
            np.matmul(x[r * b:(r + 1) * b], self.gt[r], out=dots)

    def begin_blocks(self, frames: int, anchoring_known: list[bool]) -> None:
        for r, known in enumerate(anchoring_known):
            self.begin_block(r, frames, known)
        self.matmuls = self._matmuls()

    def end_block(self, r: int) -> None:
        self.store(r)
        states = self.rng_states[r]
        if states is not None:
            self.agents[r].rng.bit_generator.state = states[1]


class Teachers:
    """The runs' scripted teachers as ``act_runs`` reads them: their shared chart and tuning, and each one's
    memory, taken from its Autopilot before a stretch of frames and put back after it."""

    def __init__(self, loops: list[FrameLoop]):
        self.autopilots = [loop.autopilot for loop in loops]
        a = self.autopilots[0]
        n_boats = loops[0].n_boats
        self.rows = np.array([r * n_boats + loop.teacher for r, loop in enumerate(loops)], dtype=np.int64)
        self.chart = (a._tuning, a.targets, a._routes, a.aim_points, a.polar_mps, a._grid, a.boundary, a._physics,
                      float(a.config.reset_jump_m), bool(a._resets_on_contact))
        k = len(loops)
        self.memory = np.zeros((k, 3), dtype=np.int64)
        self.headings = np.zeros(k)
        self.last_xy = np.zeros((k, 2))
        self.situation = np.zeros(k, SITUATION)

    def load(self) -> None:
        for r, a in enumerate(self.autopilots):
            self.memory[r] = (a.target_index, a.side, a._last_xy is not None)
            self.headings[r] = a.desired_heading_rad
            self.last_xy[r] = a._last_xy if a._last_xy is not None else (0.0, 0.0)

    def store(self) -> None:
        for r, a in enumerate(self.autopilots):
            a.target_index, a.side = int(self.memory[r, M_TARGET]), int(self.memory[r, M_SIDE])
            a.desired_heading_rad = float(self.headings[r])
            a._last_xy = (float(self.last_xy[r, 0]), float(self.last_xy[r, 1])) if self.memory[r, M_HAS_LAST] \
                else None

    def act(self, state: np.ndarray, winds: np.ndarray, actions: np.ndarray) -> None:
        """Every teacher's action of this frame into its row of ``actions``."""
        tuning, targets, routes, aims, polar, grid, boundary, physics, jump, resets = self.chart
        act_runs(state, self.rows, winds, self.memory, self.headings, self.last_xy, self.situation, tuning, targets,
                 routes, aims, polar, grid, boundary, physics, jump, resets, actions)


class BatchLoop:
    """K FrameLoops stepped together, frame by frame (see the module docstring); ``run`` as FrameLoop.run."""

    def __init__(self, loops: list[FrameLoop]):
        check_batchable(loops)
        self.loops = loops
        first = loops[0]
        self.n_boats = b = first.n_boats
        worlds = [loop.world for loop in loops]
        self.state = np.concatenate([w._state for w in worlds])
        self.istate = np.concatenate([w._istate for w in worlds])
        for r, w in enumerate(worlds):  # each World now reads and writes its rows of the stacks
            w._state, w._istate = self.state[r * b:(r + 1) * b], self.istate[r * b:(r + 1) * b]
        self.starts = np.concatenate([w.start_poses for w in worlds])
        self.winds = np.array([w._wind for w in worlds])
        self.varying = [(r, w) for r, w in enumerate(worlds)
                        if w.config.wind_shift_std_deg > 0.0 or w.config.wind_gust_std_fraction > 0.0]
        self.counts = np.stack([loop.counts for loop in loops])
        for r, loop in enumerate(loops):
            loop.counts = self.counts[r]
        n = len(loops) * b
        self.rewards = np.zeros(n)
        self.ranges = np.empty((2, n, first.config.world.n_rays))
        self.apparent = np.empty((n, 2))
        self.x = np.empty((n, first.perception.state_size))
        self.x_unique = np.empty_like(self.x)  # the states of the kinds of boats (alike_rows)
        self.row_class, self.unique = np.zeros(n, dtype=np.int64), np.zeros(n, dtype=np.int64)
        self.bits = (self.state.view(np.int64), self.istate, self.winds.view(np.int64))
        self.observed = 0  # boats observed (one of each kind) over the frames run
        self.applied = np.zeros(n, dtype=np.int64)
        self.actions = np.zeros(n, dtype=np.int64)
        self.cmd = np.zeros(n)
        self.events = np.zeros((N_EVENTS, n), dtype=np.bool_)
        self.runs = (self.winds, self.rewards, self.events)
        self.present = np.ones(b, dtype=np.bool_)
        self.is_teacher = first.agent.is_teacher.copy()
        self.agents = AgentStacks(loops)
        self.teachers = Teachers(loops)
        w = worlds[0]
        self.course = (w._polygons, w._offsets, w._rays, w._physics)
        self.world = (self.state, self.istate, self.starts, w._polygons, w._offsets, w._physics)
        nf = first.perception
        basis, harmonics, rotation, self.perception_wind_weight = nf._bases[True]
        self.perception = (nf._neg_inv_length_scale, np.empty((n, 2 * nf.config.n_rays)), basis, harmonics, rotation)
        self.turn_rate_radps = first.turn_rate_radps
        self.target_reward = float(first.agent.config.target_reward)
        self.wire = first.config.trainer.wire_exact

    def run(self, n_frames: int, tracks=None) -> None:
        """Step every run ``n_frames`` frames; ``tracks[r]`` None or (track (T, B, 3), first step, every): keep
        run r's pose at the frames first + i * every (i < T) as Trainer's tracks do."""
        loops, agents, b = self.loops, self.agents, self.n_boats
        for r, loop in enumerate(loops):
            self.rewards[r * b:(r + 1) * b] = loop.rewards
        self.teachers.load()
        _applied_actions(self.state, self.turn_rate_radps, self.applied)
        tracking = [(r, *t) for r, t in enumerate(tracks or ()) if t is not None]
        done = 0
        while done < n_frames:
            frames = min(BLOCK_FRAMES, n_frames - done)
            agents.begin_blocks(frames, [loop.anchoring_known for loop in loops])
            for j in range(frames):
                if tracking:
                    self._keep_poses(tracking)
                self._frame(j)
            for r in range(len(loops)):
                agents.end_block(r)
            done += frames
        self.teachers.store()
        for r, loop in enumerate(loops):
            loop.rewards = self.rewards[r * b:(r + 1) * b].copy()
            loop.frame += n_frames
            loop.world.frame += n_frames

    def _keep_poses(self, tracking) -> None:
        b = self.n_boats
        for r, track, first, every in tracking:
            offset = int(self.agents.agents[r].step_count if not self.agents.fast[r] else self.agents.steps[r]) - first
            if offset >= 0 and offset % every == 0 and offset // every < track.shape[0]:
                track[offset // every] = self.state[r * b:(r + 1) * b, :3]

    def _states(self):
        """Every boat's state of this frame (float32 in wire-exact mode, as the state record carries it) and the
        rewards as the agent reads them: NearnessFourier.state's three steps, without its checks of the inputs
        (the world's arrays, of the right shapes), once for each kind of boat (``alike_rows``)."""
        polygons, offsets, rays, _ = self.course
        u = alike_rows(*self.bits, self.row_class, self.unique)
        self.observed += u
        observe_runs_kernel(self.unique[:u], self.state, self.istate, polygons, offsets, self.winds, rays, self.ranges,
                            self.apparent)
        first, second, apparent = self.ranges[0, :u], self.ranges[1, :u], self.apparent[:u]
        if not self.wire:
            exponents = self.perception[1][:u]
            perception_kernels.scaled_exponents_pair(first, second, self.perception[0], exponents)
            np.exp(exponents, out=exponents)
            perception_kernels.fold_and_project(exponents, 2, *self.perception[2:], apparent,
                                                self.perception_wind_weight, self.x_unique[:u])
            np.take(self.x_unique, self.row_class, axis=0, out=self.x)
            return self.x, self.x, self.rewards, self.rewards
        f32 = np.float32
        x = self.loops[0].perception.state(first.astype(f32), second.astype(f32), apparent, dtype=f32)[self.row_class]
        self.x[:] = x
        rewards = self.rewards.astype(f32)
        return x, self.x, rewards, rewards.astype(np.float64)

    def _frame(self, j: int) -> None:
        """One frame of every run; ``j`` is the frame's index in the block."""
        x, x64, rewards, rewards64 = self._states()
        a, b = self.agents, self.n_boats
        a.nearest_products(x64)
        left = learn_and_act_runs(a.fast, x64, rewards64, self.applied, self.present, self.is_teacher,
                                  self.target_reward, a.targets, a.steps, a.window_sums, a.schedules, a.q, a.q_offsets,
                                  a.dots, a.dot_offsets, a.norms, a.norm_offsets, a.settings, a.roles, a.memory,
                                  a.uniforms[j], self.actions, a.eventful)
        if left:
            for r in np.flatnonzero(~a.fast | a.eventful):
                self._own_step(r, j, x, rewards)
        self.teachers.act(self.state, self.winds, self.actions)
        bad, any_round = _step_runs(self.actions, self.turn_rate_radps, self.cmd, self.world, self.runs, self.counts,
                                    self.applied)
        if bad >= 0:
            raise ValueError(f"step: the yaw rate of boat {bad % b} of run {bad // b} is not finite")
        if any_round:
            self._log_rounds()
        if self.varying:
            for r, w in self.varying:  # World.step's wind shifts and gusts, from each world's own Generator
                w._vary_wind()
                self.winds[r] = w._wind

    def _own_step(self, r: int, j: int, x, rewards) -> None:
        """Run r's frame by its own SharedAgent.step, as FrameLoop.run makes it."""
        b, loop = self.n_boats, self.loops[r]
        rows = slice(r * b, (r + 1) * b)
        self.agents.before_own_step(r, j)
        decision = loop.agent.step(x[rows], rewards[rows], loop._applied(self.state[rows, S_YAW_RATE]))
        if decision.phase_change is not None or not loop.anchoring_known:
            loop.apply_anchoring(decision.anchored)
        self.actions[rows] = decision.actions
        self.agents.after_own_step(r)

    def _log_rounds(self) -> None:
        b = self.n_boats
        for i in np.flatnonzero(self.events[E_ROUND]):
            r, boat = divmod(int(i), b)
            loop = self.loops[r]
            frame = int(self.agents.agents[r].step_count if not self.agents.fast[r] else self.agents.steps[r])
            loop.round_log.append((frame, boat, int(self.counts[r, C_CONTACTS, boat])))


class BatchTrainer:
    """K Trainers (each built for its run folder: fresh or resumed) trained together in one BatchLoop; each
    run's files as its Trainer writes them alone (``Trainer.write_results`` after ``train``)."""

    def __init__(self, trainers):
        check_batchable([t.loop for t in trainers])
        self.trainers = trainers
        self.boat_frames = self.observed_boats = 0  # boats x frames stepped, and observed (BatchLoop.observed)

    def train(self, progress=None, should_stop=None) -> list:
        """Train every run up to its total_steps; ``progress(r, step, total)`` after every stretch of frames;
        when ``should_stop(step)`` turns true, every unfinished run saves its resume file and is 'interrupted'.
        Returns each run's TrainingOutcome."""
        from sail_bringup.exp_trainer import TrainingOutcome

        outcomes = [None] * len(self.trainers)
        started = time.perf_counter()
        wall_before = [t.wall_time_s for t in self.trainers]
        for t in self.trainers:
            t.folder.mkdir(parents=True, exist_ok=True)
        active = [r for r, t in enumerate(self.trainers) if t.step < t.config.agent.total_steps]
        for r in set(range(len(self.trainers))) - set(active):
            outcomes[r] = TrainingOutcome("trained", self.trainers[r].step, self.trainers[r].config.agent.total_steps)
        while active:
            loop = BatchLoop([self.trainers[r].loop for r in active])
            n = min(self._bounds(self.trainers[r]) for r in active)
            loop.run(n, [self._track(self.trainers[r]) for r in active])
            self.boat_frames, self.observed_boats = self.boat_frames + n * loop.state.shape[0], \
                self.observed_boats + loop.observed
            stop = should_stop is not None and should_stop(0)
            for r in active:
                t = self.trainers[r]
                total, every = t.config.agent.total_steps, t.config.trainer
                if every.curve_rounds and t.step % every.curve_every_steps == 0:
                    t._curve_point()
                t.wall_time_s = wall_before[r] + time.perf_counter() - started
                if progress is not None:
                    progress(r, t.step, total)
                if t.step >= total:
                    outcomes[r] = TrainingOutcome("trained", t.step, total)
                elif t.step % every.checkpoint_every_steps == 0 or stop:
                    t.save_state()
                    if stop:
                        outcomes[r] = TrainingOutcome("interrupted", t.step, total)
            active = [r for r in active if outcomes[r] is None]
        return outcomes

    @staticmethod
    def _bounds(t) -> int:
        total = t.config.agent.total_steps
        return t._chunk(t.step, total, total - t.config.trainer.track_last_steps)

    @staticmethod
    def _track(t):
        """(track, first step, every) while run ``t`` is in its tracked frames, else None."""
        tc = t.config.trainer
        first = t.config.agent.total_steps - tc.track_last_steps
        if not tc.track_last_steps or t.step < first:
            return None
        return t.track, first, tc.track_every_steps
