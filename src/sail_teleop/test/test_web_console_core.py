"""The web console's ROS-free parts: the browser's keys as keyboard_node's key names, the JSON each page gets
(everything first, then only what changed), clean rounds, the teaching's progress and the time the person is still
needed at the keys, what the keys steer."""

from __future__ import annotations

import json
import math
import re

import pytest
from sail_sim.core import WorldConfig, default_course, describe
from sail_teleop.core import KeyDecoder, KeyState
from sail_teleop.core.console import BROWSER_KEYS, CAPTURED_KEYS, RESET_JUMP_M, ConsoleState, Tail, key_name
from sail_teleop.core.keys import CCW, CW, NO_TURN
from sail_teleop.core.progress import RoundTimer, duration_text, parse_progress
from sail_teleop.core.steering import parse_steering

WORLD = describe(WorldConfig(), default_course(), ("teacher", "robot1"))


@pytest.mark.parametrize(("browser", "terminal"), [
    ("ArrowLeft", b"\x1b[D"), ("ArrowRight", b"\x1b[C"), ("ArrowUp", b"\x1b[A"), ("ArrowDown", b"\x1bOB"),
    (" ", b" "), ("Enter", b"\r"), ("Tab", b"\t"), ("Backspace", b"\x7f"), ("a", b"a"), ("\u00e4", "\u00e4".encode()),
])
def test_a_browser_key_has_the_name_keyboard_node_gives_the_same_key(browser, terminal):
    decoder = KeyDecoder()
    assert [key_name(browser)] == decoder.feed(terminal) + decoder.flush()


@pytest.mark.parametrize("browser", ["Shift", "Control", "F1", "Home", "PageDown", "", "ab", "\x07", "Dead"])
def test_keys_without_a_name_are_not_sent(browser):
    assert key_name(browser) is None


def test_old_browser_names_and_escape():
    assert key_name("Spacebar") == "space" and key_name("Esc") == key_name("Escape") == "escape"
    assert set(CAPTURED_KEYS) <= set(BROWSER_KEYS)


def test_the_page_keys_drive_the_hold_model_as_the_terminal_does():
    keys = KeyState(turn_rate_radps=0.7)
    keys.press(key_name("ArrowLeft"), 0.0)
    assert keys.held(0.5) == CCW
    for t in (0.6, 0.65, 0.7, 0.75, 0.8):  # the page's repeats while the key is held
        keys.press(key_name("ArrowLeft"), t)
    assert keys.held(0.9) == CCW and keys.held(0.96) == NO_TURN  # released after 0.8: 0.15 s later it stops
    keys.press(key_name("ArrowRight"), 1.0)
    assert keys.held(1.1) == CW
    keys.press(key_name(" "), 1.2)
    assert keys.held(1.2) == NO_TURN


def test_tail_gives_the_items_after_those_seen_and_forgets_the_oldest():
    tail = Tail(3)
    for i in range(5):
        tail.append(i)
    assert tail.total == 5
    assert tail.since(0) == (2, [2, 3, 4])  # 0 and 1 are gone
    assert tail.since(4) == (4, [4])
    assert tail.since(5) == (5, [])


def state_with_world(**kwargs) -> ConsoleState:
    state = ConsoleState("teacher", **kwargs)
    state.set_world(WORLD)
    return state


def test_before_the_world_a_page_gets_no_course_and_no_boats():
    state = ConsoleState()
    message = state.snapshot()
    assert message["reset"] and "world" not in message and message["boats"] == {} and message["phase"] is None
    assert message["keys"]["named"]["ArrowLeft"] == "left" and message["keys"]["repeat_interval_ms"] == 50


def test_the_world_as_the_page_draws_it():
    message = state_with_world().snapshot()
    world = message["world"]
    assert world["boundary"] == default_course().boundary.tolist()
    assert [t["name"] for t in world["targets"]] == ["east", "west"]
    assert world["targets"][0]["polygon"] == default_course().targets[0].tolist()
    assert world["boats"] == ["teacher", "robot1"] and world["frame_rate_hz"] == 40.0
    assert world["wind_from_deg"] == 22.5 and world["turn_rate_radps"] == pytest.approx(math.radians(40))
    assert set(message["boats"]) == {"teacher", "robot1"} and message["teacher"] == "teacher"
    json.dumps(message, allow_nan=False)  # what the stream sends


def test_odom_gives_pose_speed_and_a_track_point_every_spacing():
    state = state_with_world(track_spacing_m=0.5)
    for i in range(11):  # 0.1 m a frame: a point every 5 frames
        state.on_odom("teacher", (0.1 * i, 0.0, 0.3), (3.0, 4.0), 0.7, i)
    teacher = state.snapshot()["boats"]["teacher"]
    assert (teacher["x"], teacher["y"], teacher["yaw"]) == (pytest.approx(1.0), 0.0, 0.3)
    assert teacher["speed"] == 5.0 and teacher["yaw_rate"] == 0.7
    assert teacher["track"] == [[0.0, 0.0], [0.5, 0.0], [1.0, 0.0]]
    assert state.snapshot()["frame"] == 10
    assert state.snapshot()["boats"]["robot1"]["x"] is None  # no odom yet
    state.on_odom("nobody", (0.0, 0.0, 0.0), (0.0, 0.0), 0.0, 11)  # a boat the world lacks: ignored


def test_the_current_target_follows_the_events():
    state = state_with_world()
    assert state.snapshot()["boats"]["teacher"]["target_name"] == "east"
    state.on_event("teacher", "target_reached:east")
    assert state.snapshot()["boats"]["teacher"]["target_name"] == "west"
    state.on_event("teacher", "target_reached:west")
    state.on_event("teacher", "round_complete")
    state.on_event("teacher", "boundary_contact")  # keeps its place in this world: the target stays
    teacher = state.snapshot()["boats"]["teacher"]
    assert (teacher["target_name"], teacher["rounds"], teacher["contacts"]) == ("east", 1, 1)
    state.on_event("teacher", "target_reached:nowhere")
    state.on_event("teacher", "stall")
    assert state.snapshot()["boats"]["teacher"]["target"] == 0


def test_a_contact_reset_a_jump_or_a_restart_puts_the_boat_back_on_its_first_target():
    resets = ConsoleState()
    resets.set_world(describe(WorldConfig(contact_resets_to_start=True), default_course(), ("teacher",)))
    resets.on_event("teacher", "target_reached:east")
    resets.on_event("teacher", "boundary_contact")
    assert resets.snapshot()["boats"]["teacher"]["target"] == 0
    state = state_with_world()
    state.on_odom("teacher", (0.0, 0.0, 0.0), (0.0, 0.0), 0.0, 0)
    state.on_event("teacher", "target_reached:east")
    state.on_odom("teacher", (RESET_JUMP_M + 1.0, 0.0, 0.0), (0.0, 0.0), 0.0, 1)  # put back at its start
    teacher = state.snapshot()["boats"]["teacher"]
    assert teacher["target"] == 0 and teacher["track"] == [[0.0, 0.0], None, [6.0, 0.0]]  # the track breaks
    state.on_event("teacher", "target_reached:east")
    state.restart()
    teacher = state.snapshot()["boats"]["teacher"]
    assert teacher["target"] == 0 and teacher["track"][-1] is None


def test_phase_and_summed_reward_rows():
    state = state_with_world()
    state.on_phase("teach")
    state.on_summed_reward(1000.0, -850.0)
    state.on_summed_reward(1000.0, -850.0)  # the latched row heard again
    state.on_summed_reward(2000.0, 120.0)
    message = state.snapshot()
    assert message["phase"] == "teach"
    assert message["rewards"] == {"from": 0, "rows": [[1000.0, -850.0], [2000.0, 120.0]]}


def test_a_page_gets_everything_first_then_only_what_changed():
    state = state_with_world()
    state.on_odom("teacher", (0.0, 0.0, 0.0), (1.0, 0.0), 0.0, 0)
    state.on_summed_reward(1000.0, -5.0)
    first, cursor = state.update(None)
    assert first["reset"] and "world" in first and first["boats"]["teacher"]["track"] == [[0.0, 0.0]]
    assert state.update(cursor) == (None, cursor)  # nothing new: no message
    state.on_odom("teacher", (1.0, 0.0, 0.0), (1.0, 0.0), 0.0, 1)
    state.on_key("left")
    second, cursor = state.update(cursor)
    assert not second["reset"] and "world" not in second and "named" not in second["keys"]
    assert second["boats"]["teacher"]["track"] == [[1.0, 0.0]] and second["boats"]["teacher"]["track_from"] == 1
    assert second["rewards"] == {"from": 1, "rows": []}
    assert second["keys"]["sent"] == 1 and second["keys"]["last"] == "left"
    other, _ = state.update(None)  # another page, opened now, gets everything
    assert other["boats"]["teacher"]["track"] == [[0.0, 0.0], [1.0, 0.0]]
    assert other["rewards"]["rows"] == [[1000.0, -5.0]]


def test_a_page_that_connected_before_the_world_gets_it_when_it_comes():
    state = ConsoleState()
    first, cursor = state.update(None)
    assert "world" not in first
    state.set_world(WORLD)
    second, cursor = state.update(cursor)
    assert second["world"]["boats"] == ["teacher", "robot1"]
    state.on_phase("record")
    assert "world" not in state.update(cursor)[0]


def test_tracks_are_bounded():
    state = state_with_world(track_points=10, track_spacing_m=0.5)
    for i in range(50):
        state.on_odom("teacher", (float(i), 0.0, 0.0), (0.0, 0.0), 0.0, i)
    teacher = state.snapshot()["boats"]["teacher"]
    assert teacher["track_from"] == 40 and len(teacher["track"]) == 10 and teacher["track"][-1] == [49.0, 0.0]


def test_a_clean_round_has_no_contact_since_the_last_round():
    state = state_with_world()
    state.on_event("robot1", "round_complete")
    state.on_event("robot1", "boundary_contact")
    state.on_event("robot1", "boundary_contact")
    state.on_event("robot1", "round_complete")  # touched on the way: not clean
    state.on_event("robot1", "round_complete")
    state.on_event("robot1", "boundary_contact")
    state.restart()  # the world starts anew: so does the round under way
    state.on_event("robot1", "round_complete")
    robot = state.snapshot()["boats"]["robot1"]
    assert (robot["rounds"], robot["clean_rounds"], robot["contacts"]) == (4, 3, 3)
    assert state.take_news() == ["robot1: round 1 done, 1 clean", "robot1: round 2 done, 1 clean",
                                 "robot1: round 3 done, 2 clean", "robot1: round 4 done, 3 clean"]
    assert state.take_news() == []  # each once


def progress(phase: str, step: int, rounds: int, left: int, anchor: int = 0, released: bool = False) -> dict:
    return parse_progress(json.dumps({"phase": phase, "step": step, "teacher_rounds": rounds,
                                      "teacher_rounds_left": left, "anchor_steps_left": anchor,
                                      "released": released}))


def teacher_at(state: ConsoleState, frame: int) -> None:
    state.on_odom("teacher", (0.0, 0.0, 0.0), (1.0, 0.0), 0.0, frame)


def test_the_teaching_from_record_to_release_and_back():
    state = state_with_world()
    teacher_at(state, 0)  # the world's first frame: the teacher's first round is timed from it
    state.on_phase("record")
    state.on_progress(progress("record", 0, 0, 11))
    assert state.take_news() == ["phase record at frame 0"]
    assert state.snapshot()["progress"]["lines"] == [
        "teaching rounds: 0 done, 11 left before the robots are released",
        "you are needed at the keys for 11 more rounds (the round time is known after your first round)"]
    teacher_at(state, 1600)
    state.on_event("teacher", "round_complete")
    state.on_progress(progress("teach", 1600, 1, 10))
    assert state.take_news() == ["phase teach at step 1,600", "teaching round 1 done, 10 left before the robots are "
                                 "released; about 6 min 40 s more at the keys"]
    view = state.snapshot()["progress"]
    assert (view["round_s"], view["needed_s"], view["released"], view["known"]) == (40.0, 400.0, False, True)
    assert view["lines"] == ["teaching rounds: 1 done, 10 left before the robots are released",
                             "you are needed at the keys for about 6 min 40 s more (10 rounds x 40 s a round)"]
    teacher_at(state, 17_600)
    state.on_progress(progress("anchor", 17_600, 11, 0, anchor=4000, released=True))
    state.on_phase("anchor")  # the latched phase heard after the progress: nothing new
    assert state.take_news() == ["phase anchor at step 17,600",
                                 "robots released at step 17,600: they sail on their own"]
    teacher_at(state, 19_600)  # 2000 of the 4000 anchored frames gone
    view = state.snapshot()["progress"]
    assert (view["released"], view["released_at_step"], view["anchor_s_left"], view["needed_s"]) == (True, 17_600,
                                                                                                      50.0, None)
    assert view["lines"] == ["teaching rounds: 11 done", "robots released at step 17,600: they sail on their own; "
                             "your boat is anchored for about 50 s more"]
    state.on_phase("teach")
    state.on_progress(progress("teach", 21_600, 11, 10))
    teacher_at(state, 22_000)
    state.on_event("teacher", "round_complete")  # the round the anchoring cut: not timed
    view = state.snapshot()["progress"]
    assert view["round_s"] == 40.0 and view["lines"] == [
        "teaching rounds: 11 done, 10 left before the robots are released",
        "you are needed at the keys for about 6 min 40 s more (10 rounds x 40 s a round)",
        "robots last released at step 17,600"]
    state.on_progress(progress("done", 30_000, 12, 0, released=True))
    assert state.take_news() == ["phase teach at frame 19,600", "phase done at step 30,000",
                                 "robots released at step 30,000: they sail on their own"]
    assert state.snapshot()["progress"]["lines"] == [
        "teaching rounds: 12 done", "done: the robots sail on their own; you are not needed at the keys"]


def test_without_progress_the_console_shows_what_it_knows():
    state = state_with_world()
    assert state.snapshot()["progress"]["lines"] == [
        "teacher rounds: 0 done (rounds left unknown: no progress from the agent yet)", "waiting for the agent's phase"]
    teacher_at(state, 5000)  # joined late: the teacher's first round heard is not whole
    state.on_event("teacher", "round_complete")
    teacher_at(state, 6600)
    state.on_event("teacher", "round_complete")
    state.on_phase("teach")
    view = state.snapshot()["progress"]
    assert (view["known"], view["teacher_rounds"], view["teacher_rounds_left"], view["round_s"]) == (False, 2, None,
                                                                                                      40.0)
    assert view["lines"] == ["teacher rounds: 2 done (rounds left unknown: no progress from the agent yet)",
                             "how long you are needed at the keys is known once the agent reports its progress"]
    teacher_at(state, 7000)
    state.on_phase("anchor")
    view = state.snapshot()["progress"]
    assert view["released"] and view["anchor_s_left"] is None
    assert view["lines"][1] == "robots released at frame 7,000: they sail on their own"
    state.on_progress(progress("anchor", 6990, 2, 0, anchor=100, released=True))  # the agent's, after its phase
    assert state.snapshot()["progress"]["released_at_step"] == 6990
    note = "(rounds left unknown: no progress from the agent yet)"
    assert state.take_news() == [f"teacher: round 1 done {note}", f"teacher: round 2 done {note}",
                                 "phase teach at frame 6,600", "phase anchor at frame 7,000",
                                 "robots released at frame 7,000: they sail on their own"]
    state.on_phase("evaluate")
    assert state.snapshot()["progress"]["lines"][1] == ("evaluation: the robots sail on their own; you are not needed "
                                                        "at the keys")


@pytest.mark.parametrize(("text", "reason"), [
    ("{", "not JSON"), ("[]", "not a JSON object"), ('{"phase": "sail"}', "phase 'sail'"),
    ('{"phase": "teach", "step": -1}', "step -1"),
    ('{"phase": "teach", "step": 1, "teacher_rounds": true}', "teacher_rounds True"),
    ('{"phase": "teach", "step": 1, "teacher_rounds": 0, "teacher_rounds_left": 1.5}', "teacher_rounds_left 1.5"),
    ('{"phase": "teach", "step": 1, "teacher_rounds": 0, "teacher_rounds_left": 1, "anchor_steps_left": 0, '
     '"released": 1}', "released 1"),
])
def test_a_malformed_progress_message_is_refused_with_the_reason(text, reason):
    with pytest.raises(ValueError, match=re.escape(reason)):
        parse_progress(text)


def test_a_progress_message_keeps_its_fields_only():
    text = json.dumps({"phase": "anchor", "step": 5, "teacher_rounds": 1, "teacher_rounds_left": 0,
                       "anchor_steps_left": 9, "released": True, "extra": [1]})
    assert parse_progress(text) == {"phase": "anchor", "step": 5, "teacher_rounds": 1, "teacher_rounds_left": 0,
                                    "anchor_steps_left": 9, "released": True}


@pytest.mark.parametrize(("seconds", "text"), [(0.4, "0 s"), (44.6, "45 s"), (60, "1 min"), (270, "4 min 30 s"),
                                               (3600, "1 h"), (3929, "1 h 5 min"), (-3, "0 s")])
def test_durations_as_a_person_reads_them(seconds, text):
    assert duration_text(seconds) == text


def test_the_round_timer_leaves_out_interrupted_rounds():
    timer = RoundTimer(40.0)
    timer.on_frame(39)  # within the world's first second
    timer.on_round(1639)
    timer.interrupt()
    timer.on_round(2000)
    timer.on_round(3700)
    assert timer.rounds == [1639, 1700] and timer.round_s() == pytest.approx(41.7375)
    timer.restart()
    timer.on_frame(40)  # a restarted world heard after its first second
    timer.on_round(100)
    assert timer.rounds == [1639, 1700] and timer.mark == 100


def test_what_the_keys_steer_goes_to_every_page():
    state = state_with_world()
    first, cursor = state.update(None)
    assert first["steering"] == {"status": None, "text": "press an arrow key to start (teleop_node not heard yet)"}
    status = parse_steering(json.dumps({"started": True, "selected": "robot1", "robots": ["robot1"],
                                        "teacher_keys": ["0", "t"]}))
    state.on_steering(status)
    second, _ = state.update(cursor)
    assert second["steering"] == {"status": status, "text": "the keys steer robot1 (taken over; 0 or t gives the keys "
                                                            "back to teacher)"}


@pytest.mark.parametrize("text", ["", "[]", '{"started": 1, "robots": []}', '{"started": true, "robots": "r"}',
                                  '{"started": true, "robots": ["a"], "selected": "b"}'])
def test_a_malformed_steering_message_is_refused(text):
    with pytest.raises(ValueError):
        parse_steering(text)
