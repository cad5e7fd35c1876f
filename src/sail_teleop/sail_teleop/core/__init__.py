"""The ROS-free core of sail_teleop: key decoding, the key-hold model and the scripted teacher.

``Autopilot`` needs sail_sim's core; it is imported on first use so that the keyboard
and teleop nodes start without loading the simulator.
"""

from sail_teleop.core.keys import QUIT, KeyBindings, KeyDecoder, KeyState, decode_all

__all__ = ["QUIT", "Autopilot", "AutopilotConfig", "KeyBindings", "KeyDecoder", "KeyState", "decode_all"]


def __getattr__(name):
    if name in ("Autopilot", "AutopilotConfig"):
        from sail_teleop.core import autopilot

        return getattr(autopilot, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
