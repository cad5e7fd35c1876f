"""What the sim waits for besides the boats' answers: the graph before frame 0, pacers after it.

``StartGate``: frame 0 waits until each boat waited for has its controller (a ``cmd_vel`` publisher) and
its listeners (see ``StartGate.missing``), every listener on the graph of a per-frame output is matched
(``StartGate.unmatched``) and each start signal has said true; after its start timeout it
goes out without them, unless a node of the graph is seen starting (``world_nodes``): that one is still
compiling or waiting for the world, and will come. ``StartWait`` decides (pure, the clock injected).
``StartSignals``: the latched ``std_msgs/Bool`` topics of ``lockstep_start_after``. ``Pacers``: the
``rosgraph_msgs/Clock`` topics of ``lockstep_paced_by``, on which a node that takes every frame without
answering (a bag recorder) says the newest frame it has taken all of; ``sail_sim.core.Pacing`` decides
when a frame may be published.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
import math
import time

from rclpy.node import Node, NodeNameNonExistentError
from rosgraph_msgs.msg import Clock
from sail_common.clock import frame_of, stamp_ns
from sail_common.qos import LATCHED, PACING_WINDOW_FRAMES
from sail_common.summary import Summary
from sail_common.world import TOPIC as WORLD_TOPIC
from std_msgs.msg import Bool

from sail_sim.core import Pacing

GRAPH_TOPICS = frozenset({"/rosout", "/parameter_events"})  # every rclpy node's own endpoints
REPORT_EVERY_S = 5.0  # how often the start gate says what frame 0 waits for
STARTING_EVERY_S = 1.0  # how often the start gate asks the graph which nodes are starting


def listens(name: str, topics: Iterable[str], world_topic: str = WORLD_TOPIC) -> bool:
    """Whether the node of fully qualified ``name``, which takes the world description, has made its frame
    endpoints: a topic besides the description, /rosout, /parameter_events and its own (under ``name``). A node
    makes them once it has taken the world (in ``WorldListener``'s callback, after compiling its kernels)."""
    own = name.rstrip("/") + "/"
    return any(t != world_topic and t not in GRAPH_TOPICS and not t.startswith(own) for t in topics)


def world_nodes(node: Node, world_topic: str = WORLD_TOPIC) -> dict[str, bool]:
    """The other nodes on the graph that subscribe to the world description, by fully qualified name, each with
    whether it ``listens``; one that does not yet is starting (it waits for the world, or compiles)."""
    found = {}
    for name, namespace in node.get_node_names_and_namespaces():
        qualified = f"{namespace.rstrip('/')}/{name}"
        if qualified == node.get_fully_qualified_name():
            continue
        try:
            subscribed = {t for t, _ in node.get_subscriber_names_and_types_by_node(name, namespace)}
            published = {t for t, _ in node.get_publisher_names_and_types_by_node(name, namespace)}
        except NodeNameNonExistentError:  # it left the graph meanwhile
            continue
        if world_topic in subscribed:
            found[qualified] = listens(qualified, subscribed | published, world_topic)
    return found


class StartWait:
    """When frame 0 goes out: as soon as nothing is missing; after ``timeout_s`` with something still missing,
    only while no node is seen starting (one that is on the graph but not ready yet will come); and when to
    say what it waits for (every ``report_every_s``)."""

    def __init__(self, timeout_s: float, clock: Callable[[], float], report_every_s: float = REPORT_EVERY_S):
        self.timeout_s = timeout_s
        self._clock = clock
        self.start_s = clock()
        self.report_every_s = report_every_s
        self._next_report_s = self.start_s + report_every_s
        self.opened = False
        self.gave_up = False  # opened on the timeout with something still missing

    @property
    def waited_s(self) -> float:
        return self._clock() - self.start_s

    def due(self, missing: Sequence[str], starting: Callable[[], Sequence[str]]) -> bool:
        """Whether frame 0 goes out now (true once); ``starting()`` is asked only after the timeout."""
        if self.opened or (missing and (self.waited_s < self.timeout_s or starting())):
            return False
        self.opened = True
        self.gave_up = bool(missing)
        return True

    def report_due(self) -> bool:
        """Whether to say now what frame 0 waits for (every ``report_every_s`` while it waits)."""
        now = self._clock()
        if self.opened or now < self._next_report_s:
            return False
        self._next_report_s = now + self.report_every_s
        return True


def waiting_line(mode: str, missing: Sequence[str], starting: Sequence[str], waited_s: float) -> str:
    """The start gate's info line: what frame 0 waits for, the nodes seen starting, and for how long."""
    return (f"{mode}: frame 0 waits for {', '.join(missing)}" + (f"; starting: {', '.join(starting)}" if starting
                                                                   else "") + f" ({waited_s:.0f} s so far)")


class StartGate:
    """Frame 0's gate on the graph, checked on the topics as resolved (remaps and namespace applied): for each
    boat waited for (``boats``, indices), what it lacks (``missing``), the start signals that have not said
    true, and the nodes seen starting; an info line every REPORT_EVERY_S names them."""

    def __init__(self, sim, boats: Sequence[int], timeout_s: float, signals: StartSignals,
                 clock: Callable[[], float] = time.monotonic):
        self._sim = sim
        self.boats = list(boats)
        self.signals = signals
        self.wait = StartWait(timeout_s, clock)
        self._clock = clock
        self._starting: tuple[float, list[str]] = (-math.inf, [])  # when asked, and what the graph said

    def missing(self, b: int) -> list[str]:
        """What boat ``b`` lacks for frame 0: a publisher of its cmd_vel (its controller), a subscriber of each
        per-frame output, a publisher and a subscriber of each output left to other nodes (one that makes it
        from the sim's outputs), and the end of its state that is not on the graph while the other is (its
        publisher, perception, and its subscriber, the agent, have not found each other yet): frame 0 would be
        lost."""
        sim, outputs = self._sim, self._sim.outputs.boats[b]
        lacks = [f"a publisher of {sim._cmd_subs[b].topic_name}"] if sim.count_publishers(
            sim._cmd_subs[b].topic_name) == 0 else []
        lacks += [f"a subscriber of {pub.topic_name}" for pub in outputs.per_frame if pub.get_subscription_count() == 0]
        for topic in outputs.left_to_others:
            lacks += [f"a {end} of {topic}" for end, count in (("publisher", sim.count_publishers(topic)),
                                                              ("subscriber", sim.count_subscribers(topic)))
                      if count == 0]
        state = outputs.odom_pub.topic_name.rsplit("/", 1)[0] + "/state"
        publishers, subscribers = sim.count_publishers(state), sim.count_subscribers(state)
        if (publishers == 0) != (subscribers == 0):
            lacks.append(f"a {'publisher' if publishers == 0 else 'subscriber'} of {state}")
        return lacks

    def unmatched(self) -> list[str]:
        """The per-frame outputs (of the boats waited for, ``/clock`` and the true wind) with a subscriber on the
        graph that their publisher has not matched yet: frame 0 would be lost to it, and a world held at frame 0
        (``hold_until_command``) publishes no other frame for it to hear."""
        sim = self._sim
        boats = [p for b in self.boats for p in sim.outputs.boats[b].per_frame]  # without a subscriber: ``missing``
        lacks = []
        for pub in boats + list(sim.outputs.world_per_frame):
            matched, seen = pub.get_subscription_count(), sim.count_subscribers(pub.topic_name)
            if matched < seen and (matched > 0 or pub not in boats):
                lacks.append(f"a match of every subscriber of {pub.topic_name} ({matched} of {seen})")
        return lacks

    def starting(self) -> list[str]:
        """The nodes on the graph that take the world but do not listen yet (asked every STARTING_EVERY_S)."""
        asked_s, names = self._starting
        if self._clock() - asked_s >= STARTING_EVERY_S:
            found = world_nodes(self._sim, self._sim.world_topic)
            self._starting = (self._clock(), sorted(name for name, up in found.items() if not up))
        return self._starting[1]

    def open(self, mode: str) -> bool:
        """Whether frame 0 goes out now (true once), saying what it waits for while it waits."""
        missing = [item for b in self.boats for item in self.missing(b)] + self.unmatched()
        missing += [f"{topic} to say true" for topic in self.signals.waiting()]
        log = self._sim.get_logger()
        if missing and self.wait.report_due():
            log.info(waiting_line(mode, missing, self.starting(), self.wait.waited_s))
        if not self.wait.due(missing, self.starting):
            return False
        if self.wait.gave_up:
            log.warning(f"{mode}: frame 0 goes out without {', '.join(missing)} after {self.wait.timeout_s} s, no "
                        f"node of the graph starting")
        return True


class CommandHold:
    """The boats of ``hold_until_command`` whose first taken command the world still waits for at frame 0."""

    def __init__(self, node: Node, boats: Sequence[str], held: Sequence[str]):
        self._node = node
        self._boats = list(boats)
        self.waiting = {self._boats.index(b) for b in held}

    def __bool__(self) -> bool:
        return bool(self.waiting)

    def commanded(self, b: int) -> bool:
        """Boat ``b``'s command was taken; whether that releases the world (the last boat held for)."""
        if b not in self.waiting:
            return False
        self.waiting.discard(b)
        if not self.waiting:
            self._node.get_logger().info(f"boat {self._boats[b]} sent its first cmd_vel: the world steps")
        return not self.waiting

    def say(self, mode: str) -> None:
        """Frame 0 is out: say which boats the world waits for."""
        held = [self._boats[b] for b in sorted(self.waiting)]
        self._node.get_logger().info(f"{mode}: frame 0 out; the world steps once {held} sent their first cmd_vel")


class StartSignals:
    """The latched Bool topics frame 0 waits for (``lockstep_start_after``), and what each said last."""

    def __init__(self, node: Node, topics: list):
        self._said = dict.fromkeys(topics, False)
        for topic in topics:
            node.create_subscription(Bool, topic, lambda m, t=topic: self._said.update({t: m.data}), LATCHED)

    def waiting(self) -> list[str]:
        """The topics that have not said true."""
        return [topic for topic, said in self._said.items() if not said]


class Pacers:
    """The pacers' progress (``lockstep_paced_by``) into ``Pacing``, a frame at most PACING_WINDOW_FRAMES
    ahead of each; ``on_progress`` runs after each report (the sim steps a frame held for it); a pacer passed
    over is said through ``summary``."""

    def __init__(self, node: Node, topics: list, rate_hz: float, timeout_s: float, qos,
                 on_progress: Callable[[], None], summary: Summary):
        self.pacing = Pacing(topics, PACING_WINDOW_FRAMES, timeout_s, time.monotonic)
        self._summary = summary
        self._rate_hz = rate_hz
        self._on_progress = on_progress
        self._silence = f"no progress from a pacer of {topics} within {timeout_s} s"
        for topic in topics:
            node.create_subscription(Clock, topic, lambda m, t=topic: self._report(t, m), qos)

    @property
    def timeouts(self) -> int:
        """Times a pacer was passed over: it held a frame for the timeout."""
        return self.pacing.timeouts

    def _report(self, topic: str, msg: Clock) -> None:
        self.pacing.report(topic, frame_of(stamp_ns(msg.clock), self._rate_hz))
        self._on_progress()

    def may_publish(self, frame: int) -> bool:
        """Whether ``frame`` may be published now (warns when a pacer is passed over)."""
        passed_over = self.pacing.timeouts
        if not self.pacing.may_publish(frame):
            return False
        self._summary.add(f"lockstep: {self._silence}; going on without it until it catches up",
                          self.pacing.timeouts - passed_over)
        return True
