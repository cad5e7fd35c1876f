"""The pure key model: decoding terminal bytes, and press / repeat / release / timeout / both keys."""

import math

from hypothesis import given
from hypothesis import strategies as st
import pytest
from sail_teleop.core import QUIT, KeyBindings, KeyDecoder, KeyState, decode_all

RATE = math.radians(40.0)


def make_state(**kw) -> KeyState:
    return KeyState(turn_rate_radps=RATE, hold_timeout_s=0.5, repeat_timeout_s=0.1, **kw)


def test_idle_is_zero():
    assert make_state().command(0.0) == 0.0


def test_press_turns_full_left_then_times_out():
    s = make_state()
    assert s.press("left", 10.0)
    assert s.command(10.0) == RATE
    assert s.command(10.49) == RATE  # the first hold bridges the repeat delay
    assert s.command(10.51) == 0.0


def test_right_is_negative():
    s = make_state()
    s.press("right", 1.0)
    assert s.command(1.2) == -RATE


def test_auto_repeat_holds_and_release_stops_within_the_repeat_timeout():
    s = make_state()
    s.press("left", 0.0)
    t = 0.45  # first repeat after a 0.45 s repeat delay, then every 40 ms
    while t < 3.0:
        s.press("left", t)
        assert s.command(t + 0.039) == RATE
        t += 0.04
    last = t - 0.04
    assert s.command(last + 0.099) == RATE
    assert s.command(last + 0.101) == 0.0  # released: stops after repeat_timeout_s, not hold_timeout_s


def test_repeat_never_shortens_the_first_hold():
    s = make_state()
    s.press("left", 0.0)
    s.press("left", 0.05)  # a quick second event
    assert s.command(0.45) == RATE


def test_press_after_timeout_is_a_new_press():
    s = make_state()
    s.press("left", 0.0)
    s.press("left", 2.0)
    assert s.command(2.4) == RATE  # a fresh 0.5 s hold, not a 0.1 s repeat


def test_both_keys_the_later_wins():
    s = make_state()
    s.press("left", 0.0)
    s.press("right", 0.2)
    assert s.command(0.2) == -RATE
    assert s.command(0.6) == -RATE  # right's own first hold, not left's remainder
    s.press("left", 0.65)
    assert s.command(0.66) == RATE
    assert s.command(1.2) == 0.0


def test_stop_key_and_unbound_keys():
    s = make_state()
    s.press("left", 0.0)
    assert not s.press("x", 0.1)
    assert s.command(0.1) == RATE  # unbound keys change nothing
    assert s.press("space", 0.2)
    assert s.command(0.2) == 0.0


def test_custom_bindings():
    s = make_state(bindings=KeyBindings(left_keys=("a", "left"), right_keys=("d",), stop_keys=("s",)))
    s.press("a", 0.0)
    assert s.command(0.0) == RATE
    s.press("d", 0.1)
    assert s.command(0.1) == -RATE
    assert not s.press("right", 0.2)
    assert s.command(0.2) == -RATE


def test_bindings_refuse_a_key_bound_twice_and_bad_timeouts():
    with pytest.raises(ValueError, match="bound twice"):
        KeyBindings(left_keys=("a",), right_keys=("a",))
    with pytest.raises(ValueError, match="empty"):
        KeyBindings(left_keys=("",))
    for group in ("left_keys", "right_keys", "stop_keys"):
        with pytest.raises(ValueError, match=f"{group} is empty"):
            KeyBindings(**{group: ()})
    with pytest.raises(ValueError, match="hold_timeout_s"):
        KeyState(RATE, hold_timeout_s=math.nan)
    with pytest.raises(ValueError, match="turn_rate_radps"):
        KeyState(-RATE)
    with pytest.raises(TypeError):
        KeyState()  # the turn rate is the world's: no default of its own


def test_clock_running_backwards_ends_the_hold():
    s = make_state()
    s.press("left", 100.0)
    assert s.command(1.0) == 0.0


@given(st.lists(st.tuples(st.sampled_from(["left", "right", "space", "q"]), st.floats(0, 0.3)), max_size=30),
       st.floats(0, 1.0))
def test_command_is_always_one_of_three(events, probe_offset):
    s = make_state()
    t = 0.0
    for key, dt in events:
        t += dt
        s.press(key, t)
        assert s.command(t + probe_offset) in (RATE, 0.0, -RATE)
    assert s.command(t + 0.51) == 0.0  # everything has timed out half a second after the last event


def test_decoder_names_arrows_space_escape_and_characters():
    assert decode_all([b"\x1b[A\x1b[B\x1b[C\x1b[D", b" a", b"\x1bOD", b"\r"]) == [
        "up", "down", "right", "left", "space", "a", "left", "enter"]
    assert decode_all([b"\x1b"]) == ["escape"]
    assert decode_all([b"\x1b\x1b[C"]) == ["escape", "right"]
    assert decode_all([b"\x03"]) == [QUIT]
    assert decode_all(["é".encode()]) == ["é"]


def test_decoder_joins_a_sequence_split_across_reads():
    d = KeyDecoder()
    assert d.feed(b"\x1b") == []
    assert d.pending
    assert d.feed(b"[") == []
    assert d.feed(b"D") == ["left"]
    assert not d.pending
    assert d.feed(b"\x1b") == []
    assert d.flush() == ["escape"]
    assert d.feed(b"\x1b[") == []
    assert d.flush() == []  # an unfinished CSI is dropped, not turned into keys


def test_decoder_drops_unknown_sequences_and_unnamed_controls():
    assert decode_all([b"\x1b[1;5D", b"\x1b[3~", b"\x1b[15~", b"\x01", b"x"]) == ["left", "x"]


@given(st.lists(st.binary(max_size=8), max_size=20))
def test_decoder_never_fails_and_emits_only_names(chunks):
    for key in decode_all(chunks):
        assert isinstance(key, str) and key
        assert "\x1b" not in key
