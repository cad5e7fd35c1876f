"""Integration-test fixtures: those of every test (``sail_common.testing``), and one colcon build per session.

- ``colcon_install``: one ``colcon build`` of ros2_ws/ per session, in a temporary
  folder, with the environment that ``source install/setup.bash`` gives, and its nodes'
  kernels compiled by the install's ``sail-warm`` into a numba cache of its own (NUMBA_CACHE_DIR
  of that environment), as a user runs it after ``colcon build``.
"""

from __future__ import annotations

from pathlib import Path
import subprocess
import sys

import pytest
from sail_common.testing import *  # noqa: F403 - the fixtures, by name
from sail_common.testing import ros_env

REPO = Path(__file__).resolve().parents[1]


def sourced_env(setup_bash: Path) -> dict[str, str]:
    """The environment after ``source <setup_bash>``, as ``ros2 run`` users have it."""
    out = subprocess.run(
        ["bash", "-c", f"source '{setup_bash}' >/dev/null && env -0"],
        check=True,
        capture_output=True,
        env=ros_env(),
    ).stdout
    env = dict(item.split("=", 1) for item in out.decode().split("\0") if "=" in item)
    return ros_env(env)


class ColconInstall:
    """A colcon build of ros2_ws/ and the environment that sourcing it gives, with the install's numba cache."""

    def __init__(self, root: Path):
        self.root = root
        self.install = root / "install"
        self.numba_cache = root / "numba_cache"
        self.env = {**sourced_env(self.install / "setup.bash"), "NUMBA_CACHE_DIR": str(self.numba_cache)}

    def executable(self, package: str, name: str) -> Path:
        """What ``ros2 run <package> <name>`` runs."""
        return self.install / package / "lib" / package / name


def colcon_build(root: Path) -> subprocess.CompletedProcess:
    """``colcon build`` of ros2_ws/ into ``root``/{build,install,log}."""
    colcon = Path(sys.executable).parent / "colcon"
    return subprocess.run(
        [
            str(colcon),
            "--log-base", str(root / "log"),
            "build",
            "--base-paths", str(REPO / "ros2_ws" / "src"),
            "--build-base", str(root / "build"),
            "--install-base", str(root / "install"),
        ],
        cwd=REPO / "ros2_ws",
        capture_output=True,
        text=True,
        env=ros_env(),
        timeout=600,
    )


def warm_kernels(install: ColconInstall) -> subprocess.CompletedProcess:
    """The install's ``sail-warm`` (``ros2 run sail_common sail-warm``) in the install's environment."""
    return subprocess.run([str(install.executable("sail_common", "sail-warm"))], env=install.env,
                          capture_output=True, text=True, timeout=1200)


@pytest.fixture(scope="session")
def colcon_install(tmp_path_factory) -> ColconInstall:
    """One colcon build of the workspace per test session, its kernels compiled."""
    root = tmp_path_factory.mktemp("colcon")
    result = colcon_build(root)
    if result.returncode != 0:
        pytest.fail(f"colcon build failed:\n{result.stdout[-4000:]}\n{result.stderr[-4000:]}")
    install = ColconInstall(root)
    warmed = warm_kernels(install)
    if warmed.returncode != 0:
        pytest.fail(f"sail-warm failed:\n{warmed.stdout[-4000:]}\n{warmed.stderr[-4000:]}")
    return install


def pytest_collection_modifyitems(items):
    """The tests that run a graph of node processes share one xdist worker (``--dist loadgroup``): two such graphs
    at once on the two cores stall each other's processes past their timeouts."""
    for item in items:
        if "colcon_install" in getattr(item, "fixturenames", ()) or item.path.name == "test_demo.py":
            item.add_marker(pytest.mark.xdist_group("process_graphs"))
