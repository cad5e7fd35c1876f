"""The selection of the boat the keys steer, free of ROS: selection keys, the start, the teacher boat's command and
the robots' takeover values, the console's line."""

from __future__ import annotations

import pytest
from sail_teleop.core.steering import START_TEXT, Steering, selection_keys, steering_text


def test_selection_keys_name_the_robots_in_order_and_the_teacher():
    assert selection_keys(["robot1", "robot2"]) == {"0": None, "t": None, "1": "robot1", "2": "robot2"}
    assert selection_keys([]) == {"0": None, "t": None}


def test_select_changes_the_boat_steered_and_says_when_it_changed():
    steering = Steering(["robot1", "robot2"])
    assert steering.selected is None and not steering.selects("3") and not steering.selects("left")
    assert steering.select("2") and steering.selected == "robot2"
    assert not steering.select("2")  # already steered
    assert steering.select("1") and steering.selected == "robot1"
    assert steering.select("t") and steering.selected is None
    assert not steering.select("0")


def test_before_the_start_the_teacher_boat_gets_nothing_then_the_held_rate():
    steering = Steering(["robot1"])
    assert steering.teacher_yaw_rate(0.7) is None
    assert steering.start() and not steering.start()  # only the first key starts
    assert steering.teacher_yaw_rate(0.7) == 0.7
    steering.select("1")
    assert steering.teacher_yaw_rate(0.7) == 0.0  # straight while a robot is taken over
    assert Steering([], wait_for_first_key=False).teacher_yaw_rate(-0.7) == -0.7


def test_takeover_values_put_the_selected_robot_in_control_with_the_held_rate():
    steering = Steering(["robot1", "robot2"])
    assert steering.takeover_values(0.7) == [(0.0, 0.0), (0.0, 0.0)]
    steering.select("2")
    assert steering.takeover_values(-0.7) == [(0.0, 0.0), (1.0, -0.7)]
    assert steering.takeover_values(0.0) == [(0.0, 0.0), (1.0, 0.0)]  # in control, straight
    assert steering.status() == {"started": False, "selected": "robot2", "robots": ["robot1", "robot2"],
                                 "teacher_keys": ["0", "t"]}


@pytest.mark.parametrize("robots", [["r"] * 2, [""], [f"robot{i}" for i in range(10)]])
def test_robots_must_be_distinct_named_and_at_most_nine(robots):
    with pytest.raises(ValueError):
        Steering(robots)


def test_the_consoles_line():
    assert steering_text(None, "teacher") == f"{START_TEXT} (teleop_node not heard yet)"
    status = Steering(["robot1"]).status()
    assert steering_text(status, "teacher") == "press an arrow key to start; the keys steer teacher"
    status.update(started=True, selected="robot1")
    assert steering_text(status, "teacher") == ("the keys steer robot1 (taken over; 0 or t gives the keys back to "
                                                "teacher)")
