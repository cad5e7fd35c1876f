"""The ROS-free core of sail_teleop: key decoding, the key-hold model, the scripted teacher, a person who sails
it by key presses, and its check of a generated lake.

``Autopilot``, the person (``PersonConfig``, ``PersonModel``, ``PersonTeacher``) and ``sailable_lake`` need
sail_sim's core; they are imported on first use so that the keyboard
and teleop nodes start without loading the simulator.
"""

from sail_teleop.core.keys import QUIT, KeyBindings, KeyDecoder, KeyState, decode_all

__all__ = ["QUIT", "Autopilot", "AutopilotConfig", "KeyBindings", "KeyDecoder", "KeyState", "PersonConfig",
           "PersonModel", "PersonTeacher", "SailableLake", "UnsailableLakeError", "decode_all", "sailable_lake"]
_LAZY = {"Autopilot": "autopilot", "AutopilotConfig": "autopilot", "PersonConfig": "person", "PersonModel": "person",
         "PersonTeacher": "person", "SailableLake": "lakes", "UnsailableLakeError": "lakes", "sailable_lake": "lakes"}


def __getattr__(name):
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(f"sail_teleop.core.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
