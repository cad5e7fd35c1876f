"""Read a ROS 2 XML launch file into the graph's ``NodeSpec`` list, as ``ros2 launch`` would start it.

The ``launch`` package is not on PyPI, so the runner reads the project's launch files itself; the
files are ordinary ROS 2 XML launch files (``share/sail_bringup/launch/``) that ``ros2 launch``
runs unchanged on a ROS install, and this reader is what CI tests them with. It reads the subset
the files use and refuses anything else with ``LaunchFileError`` naming the element or
attribute (never ignores it):

- ``<launch>`` holding ``<arg name default? description?/>``, ``<node>``, ``<include file>``
  (with ``<arg name value/>`` children) and ``<let name value/>``;
- ``<node pkg exec name? namespace? output? if? unless?>`` with ``<param name value/>``,
  ``<param from="FILE"/>`` (a parameter file: the ``ros__parameters`` of every key that matches the
  node's qualified name as rcl matches it, ``*`` and ``**`` wildcards included, later keys winning)
  and ``<remap from to/>`` children;
- substitutions ``$(var NAME)``, ``$(find-pkg-share PKG)``, ``$(env NAME [DEFAULT])``;
- ``if`` / ``unless``: the value, after substitution, is true for ``true`` / ``1`` and false for
  ``false`` / ``0`` (anything else is an error, as in ``ros2 launch``).

Parameter values are typed as ``ros2 launch`` types them: YAML scalars and lists (``2`` an
integer, ``2.0`` a double, ``true`` a bool, ``[a, b]`` a string list, ``''`` an empty string).
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
import importlib.util
import os
from pathlib import Path
import re
import xml.etree.ElementTree as ET

import yaml

from sail_bringup.graph import NodeSpec

SUBSTITUTION = re.compile(r"\$\((\S+)((?:\s+[^)]*)?)\)")
NODE_ATTRIBUTES = {"pkg", "exec", "name", "namespace", "output", "if", "unless"}


class LaunchFileError(ValueError):
    """The launch file uses something this reader does not do, or is malformed."""


def _attributes(element: ET.Element, allowed: set[str], required: set[str], where: str) -> dict[str, str]:
    extra = set(element.attrib) - allowed
    if extra:
        raise LaunchFileError(f"{where}: <{element.tag}> attribute(s) {sorted(extra)} not supported "
                              f"(supported: {sorted(allowed)})")
    missing = required - set(element.attrib)
    if missing:
        raise LaunchFileError(f"{where}: <{element.tag}> lacks {sorted(missing)}")
    return dict(element.attrib)


class LaunchReader:
    """Reads launch files with the given arguments; ``package_share(pkg)`` is ``$(find-pkg-share pkg)``."""

    def __init__(self, package_share: Callable[[str], Path]):
        self.package_share = package_share

    def specs(self, path: str | os.PathLike, arguments: Mapping[str, object] | None = None) -> list[NodeSpec]:
        """Every node the file starts, in order, with ``arguments`` (name -> value, as ``name:=value``)."""
        given = {str(k): _text(v) for k, v in (arguments or {}).items()}
        scope, declared, specs = dict(given), set(), []
        self._file(Path(path), scope, declared, specs)
        unknown = set(given) - declared
        if unknown:
            raise LaunchFileError(f"{path}: no argument {sorted(unknown)} (declared: {sorted(declared)})")
        return specs

    def _file(self, path: Path, scope: dict, declared: set, specs: list) -> None:
        """One file's elements; an included file sees the launch configurations set so far, as in ROS."""
        try:
            root = ET.parse(path).getroot()
        except (OSError, ET.ParseError) as exc:
            raise LaunchFileError(f"{path}: {exc}") from None
        if root.tag != "launch":
            raise LaunchFileError(f"{path}: the root element is <{root.tag}>, expected <launch>")
        for element in root:
            self._element(element, str(path), scope, declared, specs)

    def _element(self, element, where: str, scope: dict, declared: set, specs: list) -> None:
        if element.tag == "arg":
            a = _attributes(element, {"name", "default", "description"}, {"name"}, where)
            declared.add(a["name"])
            if a["name"] not in scope:
                if "default" not in a:
                    raise LaunchFileError(f"{where}: argument {a['name']!r} has no default and was not given")
                scope[a["name"]] = self.substitute(a["default"], scope, where)
        elif element.tag == "let":
            a = _attributes(element, {"name", "value"}, {"name", "value"}, where)
            scope[a["name"]] = self.substitute(a["value"], scope, where)
        elif element.tag == "node":
            spec = self._node(element, scope, where)
            if spec is not None:
                specs.append(spec)
        elif element.tag == "include":
            self._include(element, where, scope, declared, specs)
        else:
            raise LaunchFileError(f"{where}: element <{element.tag}> not supported "
                                  "(supported: arg, let, node, include)")

    def substitute(self, text: str, scope: Mapping[str, str], where: str) -> str:
        """``text`` with every ``$(...)`` substitution replaced."""
        def one(match: re.Match) -> str:
            kind, rest = match.group(1), match.group(2).split()
            if kind == "var" and len(rest) == 1:
                if rest[0] not in scope:
                    raise LaunchFileError(f"{where}: $(var {rest[0]}) names no argument declared before it")
                return scope[rest[0]]
            if kind == "find-pkg-share" and len(rest) == 1:
                return str(self.package_share(rest[0]))
            if kind == "env" and len(rest) in (1, 2):
                value = os.environ.get(rest[0], rest[1] if len(rest) == 2 else None)
                if value is None:
                    raise LaunchFileError(f"{where}: environment variable {rest[0]} is not set")
                return value
            raise LaunchFileError(f"{where}: substitution $({match.group(1)}{match.group(2)}) not supported "
                                  "(supported: var, find-pkg-share, env)")

        return SUBSTITUTION.sub(one, text)

    def _condition(self, attributes: Mapping[str, str], scope, where: str) -> bool:
        for key, wanted in (("if", True), ("unless", False)):
            if key in attributes:
                value = self.substitute(attributes[key], scope, where).strip().lower()
                if value not in ("true", "false", "1", "0"):
                    raise LaunchFileError(f"{where}: {key}={attributes[key]!r} is {value!r}, not true or false")
                if (value in ("true", "1")) != wanted:
                    return False
        return True

    def _node(self, element, scope, where: str) -> NodeSpec | None:
        a = _attributes(element, NODE_ATTRIBUTES, {"pkg", "exec"}, where)
        if not self._condition(a, scope, where):
            return None
        a = {k: self.substitute(v, scope, where) for k, v in a.items() if k not in ("if", "unless")}
        name = a.get("name")
        namespace = a.get("namespace", "")
        parameters: dict[str, object] = {}
        remaps: list[tuple[str, str]] = []
        for child in element:
            if child.tag == "param":
                parameters.update(self._param(child, _node_path(namespace, name), scope, where))
            elif child.tag == "remap":
                r = _attributes(child, {"from", "to"}, {"from", "to"}, where)
                remaps.append((self.substitute(r["from"], scope, where), self.substitute(r["to"], scope, where)))
            else:
                raise LaunchFileError(f"{where}: <node> child <{child.tag}> not supported (supported: param, remap)")
        return NodeSpec(a["pkg"], a["exec"], namespace=namespace, parameters=parameters, remaps=tuple(remaps),
                        name=name or "")

    def _param(self, child, node_path: str | None, scope, where: str) -> dict[str, object]:
        if "from" in child.attrib:
            p = _attributes(child, {"from"}, {"from"}, where)
            return _parameter_file(Path(self.substitute(p["from"], scope, where)), node_path, where)
        p = _attributes(child, {"name", "value"}, {"name", "value"}, where)
        return {p["name"]: _typed(self.substitute(p["value"], scope, where))}

    def _include(self, element, where: str, scope: dict, declared: set, specs: list) -> None:
        a = _attributes(element, {"file"}, {"file"}, where)
        for child in element:
            if child.tag != "arg":
                raise LaunchFileError(f"{where}: <include> child <{child.tag}> not supported (supported: arg)")
            c = _attributes(child, {"name", "value"}, {"name", "value"}, where)
            scope[c["name"]] = self.substitute(c["value"], scope, where)
        self._file(Path(self.substitute(a["file"], scope, where)), scope, declared, specs)


def _text(value: object) -> str:
    """An argument value as the command line gives it (``mode:=lockstep``, ``resume:=true``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    return str(value)


def _typed(text: str) -> object:
    """A parameter value typed as ros2 launch types it (YAML); an empty value is the empty string."""
    if text == "":
        return ""
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        return text
    return value if isinstance(value, (bool, int, float, str, list)) else text


def _node_path(namespace: str, name: str | None) -> str | None:
    """The node's fully qualified name (``/robot1/sail_perception``); None when the launch file names no node."""
    if not name:
        return None
    return "/" + "/".join(t for t in (*namespace.split("/"), name) if t)


def _key_matches(key: str, node_path: str | None) -> bool:
    """Whether a parameter file's node key matches the node as rcl matches it: ``*`` one name token, ``**``
    any number of them (``/**``, ``/**/sail_nmea``, ``/robot1/*``); a key without a leading slash is absolute."""
    tokens = [t for t in key.split("/") if t]
    if node_path is None:
        return all(t == "**" for t in tokens)
    pattern = "".join("(?:/[^/]+)*" if t == "**" else "/" + re.escape(t).replace(r"\*", "[^/]*") for t in tokens)
    return re.fullmatch(pattern or "/", node_path) is not None


def _parameter_file(path: Path, node_path: str | None, where: str) -> dict[str, object]:
    """The values a parameter file gives the node: every section whose key matches it, later ones winning."""
    try:
        data = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise LaunchFileError(f"{where}: parameter file {path}: {exc}") from None
    if not isinstance(data, dict):
        raise LaunchFileError(f"{where}: parameter file {path}: not a mapping of node names")
    values: dict[str, object] = {}
    for key, section in data.items():
        if not _key_matches(str(key), node_path):
            continue
        if not isinstance(section, dict) or not isinstance(section.get("ros__parameters", {}), dict):
            raise LaunchFileError(f"{where}: parameter file {path}: no ros__parameters mapping")
        values.update(section.get("ros__parameters", {}))
    return values


def package_share(package: str) -> Path:
    """``$(find-pkg-share package)``: the ament index's share directory (a colcon install sourced), else the
    package's source folder (a development install: ``config/`` and ``launch/`` live there)."""
    try:
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        return Path(get_package_share_directory(package))
    except (ImportError, LookupError, OSError, ValueError, PackageNotFoundError):
        pass
    spec = importlib.util.find_spec(package)
    if spec is not None and spec.submodule_search_locations:
        source = Path(next(iter(spec.submodule_search_locations))).parent
        if (source / "package.xml").is_file():
            return source
    raise LaunchFileError(f"$(find-pkg-share {package}): no such package (not in the ament index, no source folder)")


def install_share(prefix_of: Mapping[str, Path]) -> Callable[[str], Path]:
    """``$(find-pkg-share)`` of a colcon install: ``<prefix>/share/<package>`` of each package's prefix."""
    def share(package: str) -> Path:
        if package not in prefix_of:
            raise LaunchFileError(f"$(find-pkg-share {package}): not among the install's packages {sorted(prefix_of)}")
        return Path(prefix_of[package]) / "share" / package
    return share
