"""Course files from untrusted hands: only regular files of bounded size, UTF-8, YAML without alias bombs, and
a validation whose cost grows as k log k in the vertices."""

from __future__ import annotations

import math
import os
from pathlib import Path
import resource
import subprocess
import sys

import numpy as np
import pytest
from sail_sim.core import Course, CourseError, default_course
from sail_sim.core.course import MAX_COURSE_FILE_BYTES, MAX_YAML_ALIAS_NODES
import yaml

CHILD_MEMORY_BYTES = 1 << 30  # a child that tries to hold a course of gigabytes fails with MemoryError
CHILD_CODE = """
import sys
from sail_sim.core import Course, CourseError
try:
    Course.from_yaml(sys.argv[1])
    print("loaded")
except CourseError as exc:
    print(exc)
"""


def _limit_memory() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (CHILD_MEMORY_BYTES, CHILD_MEMORY_BYTES))


def from_yaml_in_child(path) -> tuple[int, str]:
    """(exit code, last line printed) of Course.from_yaml(path) in a child process with 1 GiB of address space
    (the timeout only ends a child that hangs: it is no part of what is asserted)."""
    done = subprocess.run([sys.executable, "-c", CHILD_CODE, str(path)], capture_output=True, text=True,
                          timeout=120, preexec_fn=_limit_memory, env={**os.environ, "PYTHONFAULTHANDLER": "1"})
    lines = (done.stdout.strip() or done.stderr.strip() or "-").splitlines()
    return done.returncode, lines[-1]


def test_a_device_a_pipe_and_a_folder_are_refused_unread(tmp_path):
    fifo = tmp_path / "course.fifo"
    os.mkfifo(fifo)
    for path in ("/dev/zero", fifo, tmp_path):
        assert from_yaml_in_child(path) == (0, f"{path}: cannot read the course (not a regular file)")


def test_a_file_larger_than_the_limit_is_refused(tmp_path):
    path = tmp_path / "padded.yaml"
    text = yaml.safe_dump(default_course().to_dict())
    path.write_text(text + "#" * (MAX_COURSE_FILE_BYTES - len(text)))  # exactly at the limit: loads
    assert Course.from_yaml(path) == default_course()
    path.write_text(text + "#" * (MAX_COURSE_FILE_BYTES + 1 - len(text)))
    with pytest.raises(CourseError) as info:
        Course.from_yaml(path)
    assert str(info.value) == f"{path}: larger than {MAX_COURSE_FILE_BYTES} bytes, the most a course file may be"


def test_undecodable_bytes_are_refused_naming_the_file(tmp_path):
    path = tmp_path / "random.yaml"
    data = np.random.default_rng(0).bytes(4096)
    path.write_bytes(data)
    with pytest.raises(CourseError) as info:
        Course.from_yaml(path)
    try:
        data.decode("utf-8")
    except UnicodeDecodeError as exc:
        first = exc.start
    assert str(info.value) == f"{path}: not UTF-8 text (byte {first} cannot be decoded)"
    assert isinstance(info.value, ValueError)


def _alias_bomb(levels: int = 9, width: int = 9) -> str:
    """``levels`` lists of ``width`` aliases of the list before: width ** levels scalars from a few hundred bytes."""
    lines = ["l0: &l0 [" + ", ".join(["0"] * width) + "]"]
    for n in range(1, levels):
        lines.append(f"l{n}: &l{n} [" + ", ".join([f"*l{n - 1}"] * width) + "]")
    return "\n".join(lines) + "\n"


def test_an_alias_bomb_is_refused_before_it_expands(tmp_path):
    path = tmp_path / "bomb.yaml"
    path.write_text(_alias_bomb())
    assert len(path.read_bytes()) < 800
    assert from_yaml_in_child(path) == (0, f"{path}: its aliases repeat more than {MAX_YAML_ALIAS_NODES} nodes")


def test_an_alias_inside_the_node_it_names_is_refused(tmp_path):
    path = tmp_path / "loop.yaml"
    path.write_text("boundary: &b [[0, 0], [1, 0], *b]\n")
    assert from_yaml_in_child(path) == (0, f"{path}: the alias *b lies inside the node it names")


def test_a_few_plain_aliases_are_fine(tmp_path):
    path = tmp_path / "aliases.yaml"
    data = default_course().to_dict()
    path.write_text(yaml.safe_dump({k: data[k] for k in ("boundary", "targets")})
                    + "starts: [&s [0.0, 10.0, -67.5], *s, *s]\n")
    course = Course.from_yaml(path)
    assert course.boundary.tolist() == default_course().boundary.tolist()
    assert course.starts.tolist() == [[0.0, 10.0, math.radians(-67.5)]] * 3


def test_deep_nesting_and_huge_numbers_are_refused_cleanly(tmp_path):
    deep = tmp_path / "deep.yaml"
    deep.write_text("boundary: " + "[" * 20_000 + "]" * 20_000 + "\n")
    with pytest.raises(CourseError, match=f"^{deep}: cannot read the course \\(nested too deeply\\)$"):
        Course.from_yaml(deep)
    huge = tmp_path / "huge.yaml"
    data = default_course().to_dict()
    data["boundary"][0][0] = 10 ** 400
    huge.write_text(yaml.safe_dump(data))
    with pytest.raises(CourseError, match=f"^{huge}: boundary: not a list of \\[x, y\\] points"):
        Course.from_yaml(huge)


# --- validation ---------------------------------------------------------------------------------


def wavy_boundary(k: int) -> np.ndarray:
    """A valid, concave k-vertex area about the default course's targets and starts."""
    angle = np.linspace(0.0, 2.0 * math.pi, k, endpoint=False)
    radius = 90.0 + 5.0 * np.sin(40.0 * angle)
    return np.column_stack([1.5 * radius * np.cos(angle), radius * np.sin(angle)])


def course_with(boundary: np.ndarray, targets=None) -> Course:
    base = default_course()
    return Course(boundary=boundary, targets=base.targets if targets is None else targets, starts=base.starts)


class CallBudget:
    """Counts the Python function calls made while active and stops the code under test past ``limit``."""

    def __init__(self, limit: int):
        self.limit, self.calls = limit, 0

    def __enter__(self):
        sys.setprofile(self._count)
        return self

    def __exit__(self, *exc):
        sys.setprofile(None)

    def _count(self, frame, event, arg):
        if event == "call":
            self.calls += 1
            if self.calls > self.limit:
                sys.setprofile(None)
                raise RuntimeError(f"more than {self.limit} Python calls")


def test_a_4000_vertex_boundary_validates_without_pairwise_python_work():
    course = course_with(wavy_boundary(4000))
    course.validate()  # compiles and caches what the referee's kernels need
    with CallBudget(2_000) as budget:
        course.validate()
    assert budget.calls < 2_000


def test_a_4000_vertex_boundary_crossing_itself_is_refused_naming_the_edges():
    boundary = wavy_boundary(4000)
    boundary[[1000, 3000]] = boundary[[3000, 1000]]  # two far-apart vertices swapped: edges 999-1000, 2999-3000 cross
    with pytest.raises(CourseError) as info:
        course_with(boundary).validate()
    assert str(info.value) == "boundary: edges 999 and 3000 intersect (the polygon must not cross itself)"


@pytest.mark.parametrize("boundary, message", [
    ([(0, 0), (10, 0), (10, 10), (5, 0), (0, 10)], "boundary: edges 0 and 2 intersect"),  # a vertex on edge 0
    ([(0, 0), (10, 0), (10, 10), (0, 10), (10, 0)], "boundary: edges 0 and 3 intersect"),
    ([(0, 0), (10, 0), (10, 10), (10, 5)], "boundary: edges 1 and 3 intersect"),  # folds back along edge 1
    ([(0, 0), (10, 0), (10, 10), (10, 10), (0, 10)], "boundary: vertices 2 and 3 coincide"),
])
def test_small_polygons_that_touch_themselves_are_refused(boundary, message):
    with pytest.raises(CourseError, match=f"^{message}"):
        course_with(np.array(boundary, dtype=np.float64)).validate()


def test_a_target_touching_the_boundary_is_refused_naming_both_edges():
    base = default_course()
    east = np.array([(60.0, -15.0), (80.0, -15.0), (80.0, 15.0), (60.0, 15.0)])
    inside = course_with(base.boundary, (east, base.targets[1]))
    assert inside.validate() is inside
    on_shore = np.array([(60.0, -40.0), (80.0, -40.0), (80.0, 15.0), (60.0, 15.0)])  # edge 0 on the south shore
    with pytest.raises(CourseError, match="^target 0 \\(east\\): vertex 0 lies outside the navigable area$"):
        course_with(base.boundary, (on_shore, base.targets[1])).validate()
    notch = np.array([(-15.0, 25.0), (15.0, 25.0), (15.0, 36.0), (-15.0, 36.0)])  # corners inside, top crosses
    with pytest.raises(CourseError, match="^target 0 \\(east\\): edge 2 crosses or touches boundary edge 3$"):
        course_with(base.boundary, (notch, base.targets[1])).validate()
    touching = np.array([(-15.0, 25.0), (15.0, 25.0), (15.0, 30.0), (-15.0, 30.0)])  # top through the notch's tip
    with pytest.raises(CourseError, match="^target 0 \\(east\\): edge 2 crosses or touches boundary edge 3$"):
        course_with(base.boundary, (touching, base.targets[1])).validate()


def test_the_shipped_courses_still_validate():
    root = Path(__file__).resolve().parents[1] / "config"
    for name in ("course_default.yaml", "course_lake.yaml"):
        assert Course.from_yaml(root / name).validate() is not None
