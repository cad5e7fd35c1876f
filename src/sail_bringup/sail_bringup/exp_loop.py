"""One frame of the node graph's calls, in one process: world, perception, agent and teacher stepped together.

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
results are memoised per distinct input (the cores are still what computes them). Anchoring
depends on the phase alone, so it is re-applied only when the phase changes. The turn rate is
the world's (``WorldConfig.max_yaw_rate_radps``), as the nodes read it from the world description.

With a recorded teacher (``teacher_bag``, ``sail-experiment --teacher-bag``; exp_teacher_bag) the
teacher's state, reward and applied yaw rate of each frame come from the bag instead, before the agent's
step; its boat in the World stays anchored, the scripted teacher is not called, and the bag's events of
the teacher's step are counted in the World's place.

Wire-exact mode rounds what the messages round: LaserScan ranges to float32 (perception then
returns the state rounded to float32, as the state record carries it) and the reward to
float32 (the reward record); yaw rates (TwistStamped, Odometry) and the apparent wind (Vector3)
stay float64.
"""

from __future__ import annotations

import numba
import numpy as np
from sail_agent.core import SharedAgent, action_of_yaw_rate, yaw_rate_of_action
from sail_perception.core import NearnessFourier
from sail_sim.core import World

from sail_bringup.exp_config import ExperimentConfig
from sail_bringup.exp_teaching import make_takeover, teacher_takes

# counts rows (per boat)
C_TARGETS, C_ROUNDS, C_CONTACTS, C_STALLS = range(4)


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


def make_autopilot(config: ExperimentConfig, course, world_config=None):
    """The teacher (sail_teleop core) in ``world_config`` (default: the config's world): the scripted teacher as
    autopilot_node builds it, or with ``teacher_model`` person-model its decisions typed by a person's hands as
    person_node types them (``PersonTeacher``, the person seeded by the run's seed)."""
    from sail_teleop.core import Autopilot, PersonConfig, PersonTeacher

    world_config = config.world if world_config is None else world_config
    if config.trainer.teacher_model == "person-model":
        return PersonTeacher(course, world_config, config.teacher, PersonConfig(seed=config.world.seed))
    return Autopilot(course, world_config, config.teacher)


class FrameLoop:
    """World, perception, agent and teacher stepped together, frame by frame (see the module docstring)."""

    def __init__(self, config: ExperimentConfig, world: World, agent: SharedAgent, autopilot,
                 rewards: np.ndarray | None = None):
        self.config = config
        self.world = world
        self.agent = agent
        self.autopilot = autopilot
        self.perception = NearnessFourier(config.perception)
        self.turn_rate_radps = config.world.max_yaw_rate_radps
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
        # A recorded teacher (exp_teacher_bag.TeacherBag) in the scripted teacher's place, or None.
        self.teacher_bag = None
        # The teacher's supervision of the robots (sail_teleop Takeover, ``takeover``), or None; ``taught``: the
        # robots it sailed in the last frame, which the agent learns from as the teacher's with this frame.
        self.takeover = make_takeover(config, world.course) if config.agent.takeover else None
        self.taught = np.zeros(self.n_boats, dtype=np.bool_)

    def _applied(self, yaw_rates: np.ndarray) -> np.ndarray:
        key = yaw_rates.tobytes()
        applied = self._applied_of_rates.get(key)
        if applied is None:
            applied = np.asarray(action_of_yaw_rate(yaw_rates, self.turn_rate_radps), dtype=np.int64)
            applied.setflags(write=False)
            self._applied_of_rates[key] = applied
        return applied

    def _rates(self, actions: np.ndarray) -> np.ndarray:
        key = actions.tobytes()
        rates = self._rates_of_actions.get(key)
        if rates is None:
            rates = yaw_rate_of_action(actions, self.turn_rate_radps)
            rates.setflags(write=False)
            self._rates_of_actions[key] = rates
        return rates

    def apply_anchoring(self, wanted: np.ndarray) -> None:
        """set_anchored for every boat whose anchoring differs from what the decision wants (a recorded
        teacher's boat stays anchored: the bag sails it)."""
        if self.teacher_bag is not None:
            wanted = wanted.copy()
            wanted[self.teacher] = True
        current = self.world.anchored
        for b in np.flatnonzero(current != wanted):
            self.world.set_anchored(int(b), bool(wanted[b]))
        self.anchoring_known = True

    def _rounds_done(self, k: int, round_complete: np.ndarray, stop_when_rounds: int) -> bool:
        """Log the rounds completed by frame k of this call; whether every boat has completed
        ``stop_when_rounds`` rounds (when that is > 0)."""
        for b in np.flatnonzero(round_complete):
            self.round_log.append((self.frame + k + 1, int(b), int(self.counts[C_CONTACTS, b])))
        return bool(stop_when_rounds) and bool(np.all(self.counts[C_ROUNDS] >= stop_when_rounds))

    def run(self, n_frames: int, track: np.ndarray | None = None, track_every: int = 1,
            stop_when_rounds: int = 0) -> int:
        """Step ``n_frames`` frames (fewer if ``stop_when_rounds`` > 0 and every boat has completed that many
        rounds, as ``counts`` holds them); keep every ``track_every``-th pose in ``track`` (T, B, 3) if given.
        Returns frames stepped."""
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
        bag = None if self.teacher_bag is None else \
            self.teacher_bag.frames(self.frame, n_frames, int(counts[C_TARGETS, teacher]), agent.schedule)
        takeover, taught = self.takeover, self.taught
        taught_now = None if takeover is None else taught
        offers = np.zeros(self.n_boats, dtype=np.int64)
        for k in range(n_frames):
            obs = observe()
            if wire:
                x = state(obs.target_ranges.astype(f32), obs.boundary_ranges.astype(f32), obs.apparent_wind_body,
                          dtype=f32)
                rewards = rewards.astype(f32)
            else:
                x = state(obs.target_ranges, obs.boundary_ranges, obs.apparent_wind_body)
            if bag is not None:
                bag.inputs(k, obs, x, rewards)
            decision = agent_step(x, rewards, applied_of(obs.applied_yaw_rate_radps), None, taught_now)
            if decision.phase_change is not None or not self.anchoring_known:
                self.apply_anchoring(decision.anchored)
            actions = decision.actions  # a fresh array: the teacher's entry is replaced by its command
            if bag is None:
                actions[teacher] = act(obs, teacher)
            if takeover is not None:
                teacher_takes(takeover, obs, decision.phase, actions, taught, offers)
            result = step_world(rates_of(actions))
            if bag is not None:
                bag.after_step(k, decision, result)
            rewards = result.reward
            if kept < n_track and k % track_every == 0:
                track[kept] = obs.pose
                kept += 1
            if _tally(result.target_reached, result.round_complete, result.boundary_contact, result.stall, counts) \
                    and self._rounds_done(k, result.round_complete, stop_when_rounds):
                self.rewards = rewards
                self.frame += k + 1
                return k + 1
        self.rewards = rewards
        self.frame += n_frames
        return n_frames
