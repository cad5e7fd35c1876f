"""Static checks of the workspace: package manifests, setup metadata, layout."""

import ast
from pathlib import Path

from catkin_pkg.package import parse_package
import pytest

from tests.workspace import EXECUTABLES, PACKAGES, REPO

KNOWN_DEPENDENCIES = {
    "rclpy", "std_msgs", "geometry_msgs", "sensor_msgs", "nav_msgs", "visualization_msgs",
    "rosgraph_msgs", "std_srvs", "diagnostic_msgs", "builtin_interfaces", "rcl_interfaces",
    "python3-numpy", "python3-scipy", "python3-yaml", "python3-matplotlib", "python3-tqdm",
    "python3-numba", "python3-shapely", "python3-pytest", "python3-hypothesis",
    "python3-pymap3d", "python3-pynmea2", "python3-serial",
} | set(PACKAGES)


def test_ros2_ws_src_reaches_src():
    link = REPO / "ros2_ws" / "src"
    assert link.is_symlink() and link.resolve() == (REPO / "src").resolve()


@pytest.mark.parametrize("package", PACKAGES)
def test_package_xml_is_valid_format_3(package):
    pkg = parse_package(str(REPO / "src" / package / "package.xml"))  # validates as it parses
    assert pkg.package_format == 3
    assert pkg.name == package
    assert pkg.get_build_type() == "ament_python"
    deps = {d.name for d in pkg.build_depends + pkg.exec_depends + pkg.test_depends}
    assert deps <= KNOWN_DEPENDENCIES, deps - KNOWN_DEPENDENCIES
    assert "rclpy" in deps


def _imported_top_modules(package: str) -> set[str]:
    names = set()
    for path in (REPO / "src" / package / package).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                names |= {a.name.split(".")[0] for a in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
                names.add(node.module.split(".")[0])
    return names


ROS_MODULE_TO_KEY = {
    "numpy": "python3-numpy", "scipy": "python3-scipy", "yaml": "python3-yaml",
    "matplotlib": "python3-matplotlib", "tqdm": "python3-tqdm", "numba": "python3-numba",
    "shapely": "python3-shapely", "pymap3d": "python3-pymap3d", "pynmea2": "python3-pynmea2",
    "serial": "python3-serial",
}


@pytest.mark.parametrize("package", PACKAGES)
def test_package_xml_declares_what_the_code_imports(package):
    pkg = parse_package(str(REPO / "src" / package / "package.xml"))
    declared = {d.name for d in pkg.build_depends + pkg.exec_depends}
    for module in _imported_top_modules(package):
        key = ROS_MODULE_TO_KEY.get(module, module)
        if key in KNOWN_DEPENDENCIES and key != package:
            assert key in declared, f"{package} imports {module} but package.xml lacks {key}"


@pytest.mark.parametrize("package", PACKAGES)
def test_package_layout(package):
    root = REPO / "src" / package
    assert (root / "resource" / package).is_file()
    assert (root / package / "__init__.py").is_file()
    assert (root / "setup.cfg").read_text().count(f"$base/lib/{package}") == 2
    setup_py = (root / "setup.py").read_text()
    assert f"package_name = '{package}'" in setup_py
    for exe in EXECUTABLES.get(package, []):
        assert f"'{exe} = {package}.nodes.{exe}:main'" in setup_py


ROS_MODULES = {"rclpy", "std_msgs", "geometry_msgs", "sensor_msgs", "nav_msgs", "visualization_msgs",
               "rosgraph_msgs", "std_srvs", "builtin_interfaces", "rcl_interfaces"}
# sail_common's ROS-free modules, which the cores share (pairing, the world's description).
PURE_COMMON = ("frames", "world", "domain", "messages")


def _imports(path: Path) -> set[str]:
    """Every module ``path`` imports absolutely, by its full dotted name."""
    imported = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            imported |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            imported.add(node.module)
    return imported


def _ros_imports(path: Path) -> set[str]:
    allowed = {f"sail_common.{name}" for name in PURE_COMMON}
    return {m for m in _imports(path)
            if m.split(".")[0] in ROS_MODULES or (m.split(".")[0] == "sail_common" and m not in allowed)}


@pytest.mark.parametrize("package", PACKAGES)
def test_core_imports_without_rclpy(package):
    """The ROS-free layer of each package never imports rclpy, message packages or sail_common's ROS plumbing."""
    if package == "sail_common":
        core_files = [REPO / "src" / package / package / f"{name}.py" for name in PURE_COMMON]
    else:
        core_files = [p for p in (REPO / "src" / package / package).rglob("*.py")
                      if "nodes" not in p.relative_to(REPO / "src" / package).parts]
    if package == "sail_bringup":  # the graph runner is ROS glue; the headless experiment and the envs are not
        core_files = [p for p in core_files if p.name.startswith(("experiment", "report", "exp_")) or "envs" in p.parts]
    assert core_files
    for path in core_files:
        assert not _ros_imports(path), f"{path} imports {_ros_imports(path)}"


def test_ci_runs_exactly_make_test():
    lines = [
        line.strip() for line in (REPO / ".ci" / "run").read_text().splitlines()
        if line.strip() and not line.startswith("#")
    ]
    assert lines[-1] == "make test"


def test_readme_opens_with_the_two_commands():
    text = (REPO / "README.md").read_text()
    first_code = text.split("```")[1]
    commands = [line for line in first_code.splitlines()[1:] if line.strip()]
    assert commands == ["make demo", "make test"]


def test_dds_discovery_never_leaves_localhost():
    for path in list(REPO.glob("**/*.py")) + [REPO / "Makefile"] + list(REPO.glob("docker/*")):
        if ".venv" in path.parts or "build" in path.parts:
            continue
        text = Path(path).read_text(errors="replace")
        for wide in ("SUBNET", "SYSTEM_DEFAULT"):
            assert "ROS_AUTOMATIC_DISCOVERY_RANGE=" + wide not in text, path
