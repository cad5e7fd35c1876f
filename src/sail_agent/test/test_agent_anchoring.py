"""agent_node's anchoring against the scripted frame source of test_agent_node: lost set_anchored replies are
timed out, sent again and counted; anchoring changed by another node is noticed on the sim's `<boat>/anchored`
reports and restored, there and in the graph of test_agent_graph with the real sim."""

import pytest
from rclpy.parameter import Parameter
from sail_agent.core import Phase
from sail_agent.nodes.anchoring import LOST_REPLY, NO_ANCHORING, OUTSIDE_CHANGE
from sail_common.qos import LATCHED, SERVICE
from sail_common.testing import spin_until, wait_for_count
from std_msgs.msg import Bool
from std_srvs.srv import SetBool
from test_agent_graph import graph  # noqa: F401 - the fixture, by name
from test_agent_node import BOATS, NODE_PARAMS, Harness, start

TIMEOUT = 1.0  # far above an in-process reply's time even on a stalling machine: only a lost reply times out
PARAMS = [*NODE_PARAMS, Parameter("service_timeout_s", value=TIMEOUT), Parameter("service_retries", value=2)]


def lose_replies(node, name: str, n: int) -> list:
    """Drop the next ``n`` replies of ``node``'s service ``name`` after its callback ran (the request is
    served, the reply lost on the way back); returns the list that counts them."""
    service = next(s for s in node.services if s.srv_name == name)
    send, lost = service.send_response, []

    def maybe_send(response, header):
        if len(lost) < n:
            lost.append(header)
        else:
            send(response, header)

    service.send_response = maybe_send
    return lost


def anchor_log(harness, boat):
    """(requested state, frame) of every set_anchored request ``boat`` got, in order."""
    return [(e[2], e[3]) for e in harness.log if e[0] == "anchor" and e[1] == boat]


class ReportingHarness(Harness):
    """The harness whose set_anchored keeps each boat's state and reports it as the sim does: latched on
    `<boat>/anchored`, at start and on every change."""

    def __init__(self, node, executor, *args):
        self.anchored = dict.fromkeys(BOATS, False)
        self.reports = {b: node.create_publisher(Bool, f"/{b}/anchored", LATCHED) for b in BOATS}
        for b in BOATS:
            self.reports[b].publish(Bool(data=False))
        super().__init__(node, executor, *args)

    def _anchor(self, boat, request, response):
        self.set_anchored(boat, request.data)
        return super()._anchor(boat, request, response)

    def set_anchored(self, boat, anchored):
        if self.anchored[boat] != anchored:
            self.anchored[boat] = anchored
            self.reports[boat].publish(Bool(data=anchored))


def test_a_lost_reply_is_timed_out_sent_again_and_counted(ros_context, executor):
    agent, harness, node = start(ros_context, executor, PARAMS)
    lost = lose_replies(node, "/teacher/set_anchored", 1)
    harness.frame_answered()  # frame 0: the teacher's release is served twice, the second reply comes
    assert len(lost) == 1
    assert anchor_log(harness, "teacher") == [(False, 0), (False, 0)]
    assert agent.anchoring.timeouts == 1
    assert agent.faults.counts == {f"/teacher/set_anchored:{LOST_REPLY}": 1}
    for _ in range(3):
        harness.frame_answered()
    assert anchor_log(harness, "teacher") == [(False, 0), (False, 0)]  # acknowledged: never asked again
    assert [e[1:] for e in harness.log if e[0] == "anchor" and e[1] != "teacher"] == [("robot1", True, 0),
                                                                                        ("robot2", True, 0)]


def test_a_call_never_answered_lets_the_frame_go_on_and_the_next_frame_asks_again(ros_context, executor):
    agent, harness, node = start(ros_context, executor, PARAMS)
    lost = lose_replies(node, "/teacher/set_anchored", 3)  # the first send and both retries
    harness.frame_answered()  # frame 0 is answered without the teacher's reply
    assert len(lost) == 3
    assert agent.anchoring.timeouts == 3 and not agent.anchoring.pending
    harness.frame_answered()  # frame 1 asks again, and gets its reply
    assert anchor_log(harness, "teacher") == [(False, 0)] * 3 + [(False, 1)]
    assert agent.faults.counts == {f"/teacher/set_anchored:{LOST_REPLY}": 3}
    harness.frame_answered()
    assert anchor_log(harness, "teacher") == [(False, 0)] * 3 + [(False, 1)]


def test_the_teacher_anchored_from_outside_during_record_is_released_again(ros_context, executor):
    agent, harness, node = start(ros_context, executor, PARAMS, harness=ReportingHarness)
    for b in BOATS:
        wait_for_count(executor, lambda b=b: node.count_subscribers(f"/{b}/anchored"), 1, what=f"{b}/anchored")
    w = harness.world.turn_rate_radps
    for _ in range(3):
        harness.frame_answered(teacher_yaw=w)
    # Another node anchors the teacher in the middle of recording.
    harness.set_anchored("teacher", True)
    spin_until(executor, lambda: agent.anchoring.outside_changes == 1, 10.0, "the agent to hear of it")
    assert agent.faults.counts == {f"/teacher/anchored:{OUTSIDE_CHANGE}": 1}
    # The next frame releases it before any command; the teacher sails its round and recording ends.
    harness.frame_answered(teacher_yaw=w)
    assert anchor_log(harness, "teacher") == [(False, 0), (False, 3)]
    first_cmd_of_3 = next(k for k, e in enumerate(harness.log) if e[0] == "cmd" and e[3] == 3)
    assert harness.log.index(("anchor", "teacher", False, 3)) < first_cmd_of_3
    assert harness.anchored == {"teacher": False, "robot1": True, "robot2": True}
    for k in range(4, 12):
        # Like the sim: an anchored teacher enters no target.
        target = k in (6, 10) and not harness.anchored["teacher"]
        harness.frame_answered(rewards=(1000.0 if target else -1.0, 0.0, 0.0), teacher_yaw=w)
    assert agent.agent.phase is Phase.TEACH
    assert agent.anchoring.outside_changes == 1
    assert harness.anchored == dict.fromkeys(BOATS, False)  # the robots released at the end of recording


@pytest.mark.slow
def test_on_the_real_sim_the_teacher_anchored_from_outside_is_released_and_recording_ends(graph, executor):  # noqa: F811
    sim, agent, probe = graph
    spin_until(executor, lambda: agent.agent is not None and agent.agent.step_count >= 50, 60.0, "50 frames")
    assert agent.agent.phase is Phase.RECORD
    outside = probe.create_client(SetBool, "/teacher/set_anchored", qos_profile=SERVICE)
    spin_until(executor, outside.service_is_ready, 10.0, "/teacher/set_anchored")
    future = outside.call_async(SetBool.Request(data=True))
    spin_until(executor, future.done, 10.0, "the outside call's reply")
    assert future.result().success
    spin_until(executor, lambda: agent.anchoring.outside_changes == 1 and not sim.world.anchored[0], 10.0,
               "the agent to release the teacher again")
    spin_until(executor, lambda: agent.agent.phase is Phase.TEACH, 240.0, "the teacher's first round")
    assert agent.anchoring.outside_changes == 1 and agent.anchoring.timeouts == 0
    assert {k: n for k, n in agent.faults.counts.items() if "anchored" in k} == {
        f"/teacher/anchored:{OUTSIDE_CHANGE}": 1}


def test_without_anchoring_the_agent_never_calls_and_counts_each_wish_to_anchor(ros_context, executor):
    agent, harness, node = start(ros_context, executor, [*PARAMS, Parameter("anchoring", value=False)])
    assert not any(n.endswith("set_anchored") for n, _ in agent.get_service_names_and_types_by_node(
        agent.get_name(), agent.get_namespace()))
    for _ in range(3):
        harness.frame_answered()  # record: the teacher sails and the robots are wished anchored
    assert anchor_log(harness, "teacher") == anchor_log(harness, "robot1") == anchor_log(harness, "robot2") == []
    assert agent.anchoring.clients == [] and agent.anchoring.reports == []
    assert agent.faults.counts == {f"robot1/set_anchored:{NO_ANCHORING}": 3, f"robot2/set_anchored:{NO_ANCHORING}": 3}
