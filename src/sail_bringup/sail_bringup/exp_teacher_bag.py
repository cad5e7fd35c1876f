"""The teacher of a recorded session: its frames read from a rosbag2 file, for ``sail-experiment --teacher-bag``.

What the bag supplies, per frame k of the schedule (the messages stamped k / frame rate, paired by
their ``header.stamp``, never by order or bag time): the teacher's state (its ``/<teacher>/state``
record, as perception published it), its reward (``/<teacher>/reward``: the reward of the step
k-1 -> k) and from its ``/<teacher>/odom`` the yaw rate applied during k-1 -> k (the applied action,
as agent_node reads it), its pose (for the tracks) and its speed. These replace the scripted teacher's
inputs to ``SharedAgent.step``; the teacher's targets, rounds, contacts and stalls are counted from its
rewards. The robots are simulated as usual; the World keeps the teacher's boat anchored at its start,
where it never moves (the boats do not interact), and the scripted teacher is not called.

Frame k of the bag is frame k of the run: the bag must hold every frame from 0 on (one more than the
run trains gives the teacher's events of the last step), and it must come from a session run under
the same schedule, since the schedule anchors the teacher itself. That is checked at every frame: a
frame whose reward, yaw rate and speed are all zero is one the teacher spent anchored (a sailing boat's
reward is never 0), and it must be so exactly when the run's schedule anchored the teacher for the step
before it (except in the first ``anchor_lag`` steps after each phase change: a realtime sim steps on its
clock, not on the agent's answer, so it may apply an anchoring late); otherwise the run stops with
``TeacherBagError`` naming the frame. The bag's world must have the values the agent takes from the world
(frame rate, turn rate, target reward, targets per round, ray count); other differences (the course, the
wind) are allowed and named in the run's summary.

The bag is read forward once, in its storage order; only the teacher's three topics are deserialised
(with rosbags' Jazzy typestore), and only for frames the run needs, so a resumed run skips to its frame.
"""

from __future__ import annotations

from dataclasses import dataclass
import math
import os
from pathlib import Path
import warnings

import numpy as np
from rosbags.rosbag2 import Reader
from sail_agent.core import Phase
from sail_common.messages import yaw_of_quaternion
from sail_common.world import WorldDescription

from sail_bringup.session_bag import TYPESTORE, cdr_stamp_ns

NS_PER_S = 1_000_000_000
POINTCLOUD2 = "sensor_msgs/msg/PointCloud2"
ODOMETRY = "nav_msgs/msg/Odometry"
STRING = "std_msgs/msg/String"
PARTS = {"state": POINTCLOUD2, "reward": POINTCLOUD2, "odom": ODOMETRY}
FLOAT32 = 7  # sensor_msgs/PointField.FLOAT32
# The world's values the agent takes from the world: a bag of another world cannot teach this run.
AGENT_WORLD_FIELDS = ("frame_rate_hz", "turn_rate_radps", "reward_target", "targets_per_round", "n_rays")
# A frame still missing a part when messages stamped this many frames later have come is missing it for good
# (25 s at 40 frames/s: far beyond a recorder's lag, so only a lost message ends a run).
MISSING_AFTER_FRAMES = 1_000
# event rows of TeacherFrames.events, in exp_loop's counts order
E_TARGET, E_ROUND, E_CONTACT, E_STALL = range(4)


class TeacherBagError(ValueError):
    """The bag cannot teach this run; the message names the bag and the reason."""


@dataclass
class TeacherFrames:
    """The teacher's inputs of frames first .. first + n - 1 and what the bag says of each step after them.

    ``states`` (n, D) float32, ``rewards`` (n,) (r of the step into the frame), ``yaw_rates`` (n,) (applied
    during the step into the frame), ``poses`` (n, 3); for the step out of each frame (into frame first + k + 1):
    ``held`` (n,) (the teacher was anchored during it), ``events`` (4, n) and ``known`` (n,) (False for a step
    past the bag's last frame). ``schedule`` is the run's (sail_agent Schedule), ``anchor_lag`` the steps after
    each of its phase changes in which the bag's anchoring may still differ from it."""

    path: Path
    first: int
    teacher: int
    schedule: object
    anchor_lag: int
    states: np.ndarray
    rewards: np.ndarray
    yaw_rates: np.ndarray
    poses: np.ndarray
    held: np.ndarray
    events: np.ndarray
    known: np.ndarray

    def inputs(self, k: int, obs, states: np.ndarray, rewards: np.ndarray) -> None:
        """Frame first + k's teacher into that frame's observation (pose, applied yaw rate), states and rewards."""
        t = self.teacher
        obs.pose[t] = self.poses[k]
        obs.applied_yaw_rate_radps[t] = self.yaw_rates[k]
        states[t] = self.states[k]
        rewards[t] = self.rewards[k]

    def after_step(self, k: int, decision, result) -> None:
        """Check that the bag's teacher was anchored during the step out of frame first + k exactly when the
        schedule anchored it (``decision``, the frame's; not in the first ``anchor_lag`` steps of a phase, nor once
        the schedule is done, which anchors nobody for the run's last step), and put the bag's events of that
        step into ``result`` (the World's, whose teacher boat stays anchored)."""
        if not self.known[k]:
            return
        t = self.teacher
        anchored = decision.anchored
        if self.held[k] != anchored[t] and decision.phase is not Phase.DONE and \
                decision.step - self.schedule.phase_start_step >= self.anchor_lag:
            frame = self.first + k + 1
            raise TeacherBagError(
                f"{self.path}: the bag's teacher {'was anchored' if self.held[k] else 'sailed'} in the step into "
                f"frame {frame}, but this run's schedule {'anchored' if anchored[t] else 'released'} it: the bag was "
                "recorded under another schedule (record_rounds, teach_rounds, anchor_steps, m), or in realtime, where "
                "anchoring may take effect late (--teacher-bag-anchor-lag)")
        ev = self.events
        result.target_reached[t] = ev[E_TARGET, k]
        result.round_complete[t] = ev[E_ROUND, k]
        result.boundary_contact[t] = ev[E_CONTACT, k]
        result.stall[t] = ev[E_STALL, k]


def _record_values(path: Path, msg, size: int, what: str) -> np.ndarray:
    """The float32 values of a ``sail_common.records`` record of ``size`` values, checked."""
    fields = list(msg.fields)
    if msg.height != 1 or msg.width != 1 or msg.is_bigendian or any(f.datatype != FLOAT32 for f in fields) \
            or sum(f.count for f in fields) != size or len(msg.data) != 4 * size:
        raise TeacherBagError(f"{path}: {what} is not a record of {size} float32 values "
                              f"(fields {[(f.name, f.count) for f in fields]}, {len(msg.data)} bytes)")
    values = np.frombuffer(np.ascontiguousarray(msg.data).tobytes(), dtype=np.float32)
    if not np.isfinite(values).all():
        raise TeacherBagError(f"{path}: {what} holds a non-finite value")
    return values


def _teacher_connections(reader: Reader, path: Path, boat: str) -> dict:
    """Each part's connection (its topic and type checked): {connection id: (connection, part)}."""
    by_topic = {c.topic: c for c in reader.connections}
    out = {}
    for part, msgtype in PARTS.items():
        topic = f"/{boat}/{part}"
        c = by_topic.get(topic)
        if c is None:
            raise TeacherBagError(f"{path}: no topic {topic} (the bag has {sorted(by_topic)})")
        if c.msgtype != msgtype:
            raise TeacherBagError(f"{path}: {topic} is {c.msgtype}, expected {msgtype}")
        if c.digest.startswith("RIHS01_") and c.digest != TYPESTORE.hash_rihs01(msgtype):
            raise TeacherBagError(f"{path}: {topic} was recorded with another definition of {msgtype} "
                                  f"({c.digest}), not Jazzy's")
        out[c.id] = (c, part)
    return out


def _bag_world(reader: Reader, path: Path) -> WorldDescription:
    """The first world description in the bag."""
    found = [c for c in reader.connections if c.topic == "/world_description" and c.msgtype == STRING]
    item = None
    if found:
        messages = reader.messages(connections=found)
        try:
            item = next(messages, None)
        finally:
            messages.close()
    if item is None:
        raise TeacherBagError(f"{path}: no /world_description in the bag (it gives the frame rate and the world "
                              "the teacher sailed)")
    try:
        return WorldDescription.from_json(TYPESTORE.deserialize_cdr(item[2], STRING).data)
    except ValueError as exc:
        raise TeacherBagError(f"{path}: /world_description: {exc}") from None


def _world_differences(path: Path, bag: WorldDescription, world: WorldDescription, teacher_boat: str) -> list[str]:
    """Refuse a bag whose world disagrees on a value the agent takes from it; the other differences."""
    wrong = [f"{name}: bag {getattr(bag, name)!r}, this run {getattr(world, name)!r}"
             for name in AGENT_WORLD_FIELDS if getattr(bag, name) != getattr(world, name)]
    if wrong:
        raise TeacherBagError(f"{path}: the bag's world cannot teach this run: " + "; ".join(wrong))
    if teacher_boat not in bag.boats:
        raise TeacherBagError(f"{path}: the bag's world has boats {list(bag.boats)}, not the teacher's "
                              f"{teacher_boat!r}")
    others = [f"world.{k}: bag {bag.world.get(k)!r}, this run {v!r}" for k, v in world.world.items()
              if bag.world.get(k) != v]
    if bag.course != world.course:
        others.append("course: the bag's teacher sailed another course")
    if others:
        warnings.warn(f"{path}: the teacher sailed another world than this run's robots: " + "; ".join(others),
                      stacklevel=3)
    return others


class TeacherBag:
    """The teacher's frames of a bag, read forward on demand (see the module docstring)."""

    def __init__(self, path: str | os.PathLike, teacher_boat: str, teacher: int, world: WorldDescription,
                 state_size: int, anchor_lag: int = 0):
        self.path = Path(path)
        self.teacher = teacher
        self.anchor_lag = anchor_lag
        self.state_size = state_size
        try:
            self._reader = Reader(self.path)
            self._reader.open()
        except Exception as exc:  # rosbags raises its own errors, and OSError, for what is not a bag
            raise TeacherBagError(f"{self.path}: not a readable rosbag2 bag ({exc})") from None
        try:
            self._connections = _teacher_connections(self._reader, self.path, teacher_boat)
            self.bag_world = _bag_world(self._reader, self.path)
            self.world_differences = _world_differences(self.path, self.bag_world, world, teacher_boat)
        except BaseException:
            self._reader.close()
            raise
        self._frame_ns = NS_PER_S / world.frame_rate_hz
        self._messages = self._reader.messages(connections=[c for c, _ in self._connections.values()])
        self._pending: dict[int, dict[str, object]] = {}
        self._newest = -1  # the newest frame a message was read for
        self._done = 0  # frames below this were handed out or skipped
        rewards = self.bag_world.world
        self._reward_boundary, self._reward_stall = rewards["reward_boundary"], rewards["reward_stall"]

    def close(self) -> None:
        self._messages.close()
        self._reader.close()

    def summary(self) -> dict:
        """What summary.json says of the bag."""
        return {"path": str(self.path), "world_differences": self.world_differences}

    # --- frames ----------------------------------------------------------------------------------

    def _frame_of(self, stamp_ns: int, topic: str) -> int:
        frame = round(stamp_ns / self._frame_ns)
        if round(frame * self._frame_ns) != stamp_ns or frame < 0:
            raise TeacherBagError(f"{self.path}: {topic} has a message stamped {stamp_ns} ns, not a frame's stamp")
        return frame

    def _read_one(self) -> bool:
        """Read the next message of the teacher's topics into its frame; False at the bag's end."""
        item = next(self._messages, None)
        if item is None:
            return False
        connection, _, raw = item
        part = self._connections[connection.id][1]
        try:
            stamp = cdr_stamp_ns(raw)
        except ValueError as exc:
            raise TeacherBagError(f"{self.path}: {connection.topic}: {exc}") from None
        frame = self._frame_of(stamp, connection.topic)
        self._newest = max(self._newest, frame)
        if frame < self._done:
            return True  # a frame before the run's (a resumed run skips to its frame)
        parts = self._pending.setdefault(frame, {})
        if part in parts:
            raise TeacherBagError(f"{self.path}: two {connection.topic} messages stamped frame {frame} (a restarted "
                                  "sim?); a bag of one session is needed")
        parts[part] = raw
        return True

    def _parts(self, frame: int, needed: tuple[str, ...]) -> dict | None:
        """The raw messages of ``needed`` parts of ``frame``, reading on as far as needed; None when the bag
        ends (or its messages have gone past the frame) without them."""
        while True:
            parts = self._pending.get(frame, {})
            if all(p in parts for p in needed):
                return parts
            if self._newest > frame + MISSING_AFTER_FRAMES or not self._read_one():
                return None

    def _decode(self, frame: int, parts: dict, with_state: bool) -> tuple:
        """(state or None, reward, yaw rate, pose, speed) of a frame's raw parts."""
        reward = float(_record_values(self.path, TYPESTORE.deserialize_cdr(parts["reward"], POINTCLOUD2), 1,
                                      f"the reward of frame {frame}")[0])
        odom = TYPESTORE.deserialize_cdr(parts["odom"], ODOMETRY)
        p, v = odom.pose.pose.position, odom.twist.twist
        values = (p.x, p.y, v.angular.z, v.linear.x, v.linear.y)
        if not all(math.isfinite(x) for x in values):
            raise TeacherBagError(f"{self.path}: the odom of frame {frame} holds a non-finite value")
        pose = (p.x, p.y, yaw_of_quaternion(odom.pose.pose.orientation))
        state = None
        if with_state:
            state = _record_values(self.path, TYPESTORE.deserialize_cdr(parts["state"], POINTCLOUD2),
                                   self.state_size, f"the state of frame {frame}")
        return state, reward, v.angular.z, pose, math.hypot(v.linear.x, v.linear.y)

    def frames(self, first: int, n: int, targets_before: int, schedule) -> TeacherFrames:
        """Frames first .. first + n - 1 (every part required) and the step after each; ``targets_before`` is
        the teacher's targets counted before frame first (rounds are every targets_per_round-th target),
        ``schedule`` the run's."""
        if first < self._done:
            raise TeacherBagError(f"{self.path}: frame {first} was read already; the bag is read forward")
        self._done = first
        for frame in [f for f in self._pending if f < first]:
            del self._pending[frame]
        out = _empty_frames(self.path, first, self.teacher, schedule, self.anchor_lag, n, self.state_size)
        after_reward = np.zeros(n)
        for k in range(n + 1):
            frame = first + k
            parts = self._parts(frame, tuple(PARTS) if k < n else ("reward", "odom"))
            if parts is None and k < n:
                raise TeacherBagError(self._missing(frame))
            if parts is None:
                break
            state, reward, yaw_rate, pose, speed = self._decode(frame, parts, k < n)
            if k < n:
                out.states[k], out.rewards[k], out.yaw_rates[k], out.poses[k] = state, reward, yaw_rate, pose
            if k > 0:
                out.known[k - 1] = True
                out.held[k - 1] = reward == 0.0 and yaw_rate == 0.0 and speed == 0.0
                after_reward[k - 1] = reward
        for frame in [f for f in self._pending if f < first + n]:
            del self._pending[frame]
        self._done = first + n
        self._events(out, after_reward, targets_before)
        return out

    def _events(self, out: TeacherFrames, rewards: np.ndarray, targets_before: int) -> None:
        """The world's events of the steps out of the frames, from their rewards (its referee gives one reward
        per step by precedence: contact, stall, target, step)."""
        world = self.bag_world
        target = out.known & (rewards >= world.reward_target)
        out.events[E_TARGET] = target
        out.events[E_CONTACT] = out.known & (rewards == self._reward_boundary)
        out.events[E_STALL] = out.known & (rewards == self._reward_stall)
        reached = targets_before + np.cumsum(target)
        out.events[E_ROUND] = target & (reached % world.targets_per_round == 0)

    def _missing(self, frame: int) -> str:
        have = sorted(self._pending.get(frame, {}))
        if self._newest < frame:
            return (f"{self.path}: the bag ends before frame {frame} (its teacher's last frame is {self._newest}); "
                    "train at most as many steps as the bag has frames")
        return f"{self.path}: frame {frame} lacks the teacher's {sorted(set(PARTS) - set(have))} in the bag"


def _empty_frames(path: Path, first: int, teacher: int, schedule, anchor_lag: int, n: int,
                  state_size: int) -> TeacherFrames:
    return TeacherFrames(path, first, teacher, schedule, anchor_lag, np.zeros((n, state_size), dtype=np.float32),
                         np.zeros(n), np.zeros(n), np.zeros((n, 3)), np.zeros(n, dtype=bool),
                         np.zeros((4, n), dtype=bool), np.zeros(n, dtype=bool))


def open_teacher_bag(config) -> TeacherBag | None:
    """The teacher bag of an ExperimentConfig (None when it has none)."""
    t = config.trainer
    if not t.teacher_bag:
        return None
    from sail_perception.core import NearnessFourier

    teacher = t.teacher_boats[0]
    return TeacherBag(t.teacher_bag, teacher, t.boats.index(teacher), config.description,
                      NearnessFourier(config.perception).state_size, t.teacher_bag_anchor_lag)
