"""sail_common.stop_early: a stop signal a node executable's Python swallows still ends it."""

from __future__ import annotations

import subprocess
import sys
import time

from sail_common.stop_early import STOP_GRACE_S, node_executable

SWALLOWED = """
import os, signal, time, weakref
from sail_common import stop_early
stop_early.install()
class Part:
    pass
part = Part()
ref = weakref.ref(part, lambda _ref: os.kill(os.getpid(), signal.SIGINT))  # raised in a callback: ignored
del part
print("swallowed", flush=True)
time.sleep(60)
"""


def test_only_a_node_executable_is_one():
    assert node_executable("/ws/install/sail_sim/lib/sail_sim/sim_node")
    assert node_executable("/p/.venv/lib/sail_teleop/keyboard_node")
    assert not node_executable("/p/.venv/bin/pytest") and not node_executable("/p/.venv/lib/python3.11/x.py")


def test_a_stop_swallowed_while_starting_ends_the_executable_within_the_grace(tmp_path):
    exe = tmp_path / "lib" / "sail_probe" / "probe_node"
    exe.parent.mkdir(parents=True)
    exe.write_text(SWALLOWED)
    start = time.monotonic()
    proc = subprocess.run([sys.executable, str(exe)], capture_output=True, text=True, timeout=30)
    took = time.monotonic() - start
    assert proc.stdout == "swallowed\n" and "KeyboardInterrupt" in proc.stderr  # Python said it ignored it
    assert proc.returncode == 0 and STOP_GRACE_S <= took < STOP_GRACE_S + 20.0


def test_elsewhere_the_handlers_stay_the_processes_own(tmp_path):
    script = tmp_path / "tool.py"
    script.write_text("import signal\nfrom sail_common import stop_early\nstop_early.install()\n"
                      "print(signal.getsignal(signal.SIGINT) is signal.default_int_handler, "
                      "signal.getsignal(signal.SIGTERM) == signal.SIG_DFL)\n")
    out = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, timeout=30).stdout
    assert out == "True True\n"
