"""The web console's ROS-free parts: the browser's keys as keyboard_node's key names, and the JSON each page gets
(everything first, then only what changed)."""

from __future__ import annotations

import json
import math

import pytest
from sail_sim.core import WorldConfig, default_course, describe
from sail_teleop.core import KeyDecoder, KeyState
from sail_teleop.core.console import BROWSER_KEYS, CAPTURED_KEYS, RESET_JUMP_M, ConsoleState, Tail, key_name
from sail_teleop.core.keys import CCW, CW, NO_TURN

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
