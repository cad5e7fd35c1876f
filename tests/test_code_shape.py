"""The shape the code keeps: no function in src/ longer than MAX_FUNCTION_LINES, no class longer than
MAX_CLASS_LINES (complexity and argument counts are ruff's, in make lint)."""

import ast
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
MAX_FUNCTION_LINES = 60
MAX_CLASS_LINES = 160


def _definitions():
    """(path, node, lines) of every function and class of the packages' code (not their tests)."""
    for path in sorted((REPO / "src").glob("*/*/**/*.py")):
        if path.relative_to(REPO / "src").parts[1] == "test":
            continue
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                yield path.relative_to(REPO), node, node.end_lineno - node.lineno + 1


def test_the_packages_are_read():
    assert sum(1 for _ in _definitions()) > 300


def test_no_long_functions():
    long = [f"{path}:{node.lineno} {node.name} ({n} lines)" for path, node, n in _definitions()
            if not isinstance(node, ast.ClassDef) and n > MAX_FUNCTION_LINES]
    assert long == []


def test_no_long_classes():
    long = [f"{path}:{node.lineno} {node.name} ({n} lines)" for path, node, n in _definitions()
            if isinstance(node, ast.ClassDef) and n > MAX_CLASS_LINES]
    assert long == []
