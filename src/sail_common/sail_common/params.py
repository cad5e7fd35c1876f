"""Declare ranged, described parameters and read them into a frozen dataclass.

A node lists its parameters once as ``ParamSpec`` entries; ``declare`` declares
each with a ``ParameterDescriptor`` (description, range or choices, read-only),
refuses an out-of-range or unknown-choice value with the reason (at start-up by
raising ``InvalidParameterValueException``, later through the set-parameters
callback), and returns the values as a frozen dataclass of the node's choosing.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
import math
from typing import Any, TypeVar

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterUninitializedException,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

T = TypeVar("T")

_TYPES = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
    list: ParameterType.PARAMETER_STRING_ARRAY,
}


@dataclass(frozen=True)
class ParamSpec:
    """One parameter: name, default (its type is the parameter's type), and constraints.

    ``low``/``high`` bound numbers (inclusive); ``choices`` restricts strings and the
    items of string lists; ``check`` is an extra predicate returning an error
    message or ``None``; ``read_only`` parameters cannot change after start-up.
    """

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    choices: Sequence[str] | None = None
    read_only: bool = False
    check: Callable[[Any], str | None] | None = None

    @property
    def kind(self) -> type:
        """The Python type of the parameter (bool before int: bool is an int)."""
        for t in (bool, int, float, str, list):
            if isinstance(self.default, t):
                return t
        raise TypeError(f"parameter {self.name}: unsupported default {self.default!r}")

    def descriptor(self) -> ParameterDescriptor:
        """The ParameterDescriptor that ros2 param describe shows."""
        kind = self.kind
        d = ParameterDescriptor(
            name=self.name,
            type=_TYPES[kind],
            description=self.description,
            read_only=self.read_only,
        )
        constraints = []
        if kind is float and (self.low is not None or self.high is not None):
            lo = -math.inf if self.low is None else float(self.low)
            hi = math.inf if self.high is None else float(self.high)
            if math.isfinite(lo) and math.isfinite(hi):
                d.floating_point_range = [FloatingPointRange(from_value=lo, to_value=hi, step=0.0)]
            constraints.append(f"{lo} <= value <= {hi}")
        if kind is int and (self.low is not None or self.high is not None):
            lo = -(2**63) if self.low is None else int(self.low)
            hi = 2**63 - 1 if self.high is None else int(self.high)
            d.integer_range = [IntegerRange(from_value=lo, to_value=hi, step=1)]
            constraints.append(f"{lo} <= value <= {hi}")
        if self.choices is not None:
            constraints.append("one of: " + ", ".join(self.choices))
        d.additional_constraints = "; ".join(constraints)
        return d

    def validate(self, value: Any) -> str | None:
        """Why ``value`` is refused, or None when it is acceptable."""
        kind = self.kind
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        reason = self._type_fault(kind, value)
        if reason is None and kind in (int, float):
            reason = self._range_fault(value)
        if reason is None and self.choices is not None:
            items = value if kind is list else [value]
            bad = [v for v in items if v not in self.choices]
            if bad:
                reason = f"{self.name}: {bad} not among {list(self.choices)}"
        if reason is None and self.check is not None:
            reason = self.check(value)
        return reason

    def _type_fault(self, kind: type, value: Any) -> str | None:
        if kind is list:
            if not isinstance(value, (list, tuple)) or not all(isinstance(v, str) for v in value):
                return f"{self.name} must be a list of strings, got {value!r}"
        elif not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
            return f"{self.name} must be a {kind.__name__}, got {value!r}"
        return None

    def _range_fault(self, value: float) -> str | None:
        bounded = self.low is not None or self.high is not None
        if bounded and not math.isfinite(value) and not (value == math.inf and self.high == math.inf):
            return f"{self.name} must be finite, got {value}"
        if self.low is not None and value < self.low:
            return f"{self.name} = {value} is below its minimum {self.low}"
        if self.high is not None and value > self.high:
            return f"{self.name} = {value} is above its maximum {self.high}"
        return None


def _value(node: Node, spec: ParamSpec) -> Any:
    try:
        value = node.get_parameter(spec.name).value
    except ParameterUninitializedException:
        # A list declared empty has no type of its own: rclpy keeps it uninitialised until set.
        if spec.kind is list:
            return []
        raise
    if spec.kind is float and isinstance(value, int):
        value = float(value)
    if spec.kind is list:
        value = list(value)
    return value


TYPE_NAMES = {bool: "a bool (true or false)", int: "an integer", float: "a double (a number with a point: "
              "2.0, not 2)", str: "a string", list: "a list of strings ([a, b])"}


def _type_reason(spec: ParamSpec, value) -> str:
    """Why a start-up value of the wrong type is refused, in one line."""
    return f"expected {TYPE_NAMES.get(spec.kind, spec.kind.__name__)}, got {type(value).__name__} {value!r}"


def declare(node: Node, specs: Sequence[ParamSpec], into: Callable[..., T]) -> T:
    """Declare ``specs`` on ``node`` and return ``into(**values)``.

    Raises ``InvalidParameterValueException`` naming the parameter and the reason
    when a start-up value (from ``-p`` or a params file) is refused. Afterwards a
    set-parameters callback refuses invalid changes with the same reasons; the
    node reads changed values through ``node.get_parameter`` or re-declares.
    """
    by_name = {s.name: s for s in specs}
    for spec in specs:
        default = spec.default
        given = node._parameter_overrides.get(spec.name)  # rclpy keeps the start-up values there
        emptied = spec.kind is list and given is not None and isinstance(given.value, list | tuple) and \
            not given.value  # rclpy takes an empty list for a byte array: it would refuse it for a string list
        try:
            if spec.kind is list and (not default or emptied):
                # An empty list has no type of its own: declare it by type, uninitialised (it reads as []).
                node.declare_parameter(spec.name, Parameter.Type.STRING_ARRAY, spec.descriptor(),
                                       ignore_override=emptied)
            else:
                node.declare_parameter(spec.name, default, spec.descriptor())
        except InvalidParameterTypeException:
            value = given.value if given is not None else None
            raise InvalidParameterValueException(spec.name, value, _type_reason(spec, value)) from None
        reason = spec.validate(_value(node, spec))
        if reason is not None:
            raise InvalidParameterValueException(spec.name, _value(node, spec), reason)

    def on_set(params: list[Parameter]) -> SetParametersResult:
        for p in params:
            spec = by_name.get(p.name)
            if spec is None:
                continue
            value = list(p.value) if spec.kind is list and p.value is not None else p.value
            reason = spec.validate(value)
            if reason is not None:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_set)
    values = {s.name: _value(node, s) for s in specs}
    if hasattr(into, "__dataclass_fields__"):
        names = {f.name for f in fields(into)}  # type: ignore[arg-type]
        values = {k: v for k, v in values.items() if k in names}
    return into(**values)
