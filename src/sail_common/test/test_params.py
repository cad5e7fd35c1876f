"""ParamSpec validation is pure; declare() is exercised through a real node."""

from dataclasses import dataclass

import pytest
from rclpy.exceptions import InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter
from sail_common.params import ParamSpec, declare

SPECS = [
    ParamSpec("rate_hz", 40.0, "frame rate", low=1.0, high=1000.0),
    ParamSpec("boats", ["a", "b"], "boat names"),
    ParamSpec("mode", "lockstep", "stepping mode", choices=("realtime", "lockstep")),
    ParamSpec("m", 10, "states", low=1, high=100),
    ParamSpec("flag", False, "a flag"),
]


@dataclass(frozen=True)
class Cfg:
    rate_hz: float
    boats: list
    mode: str
    m: int
    flag: bool


def test_validate_reasons():
    assert SPECS[0].validate(40.0) is None
    assert "below its minimum" in SPECS[0].validate(0.5)
    assert "above its maximum" in SPECS[3].validate(101)
    assert "not among" in SPECS[2].validate("fast")
    assert "must be a int" in SPECS[3].validate(True)
    assert "must be finite" in SPECS[0].validate(float("nan"))


def test_declare_reads_into_dataclass_and_refuses_bad_values(ros_context):
    node = Node("p", context=ros_context, parameter_overrides=[Parameter("m", value=7)])
    cfg = declare(node, SPECS, Cfg)
    assert cfg == Cfg(40.0, ["a", "b"], "lockstep", 7, False)
    result = node.set_parameters([Parameter("mode", value="fast")])[0]
    assert not result.successful and "not among" in result.reason
    result = node.set_parameters([Parameter("m", value=500)])[0]
    assert not result.successful
    node.destroy_node()


def test_declare_refuses_out_of_range_override(ros_context):
    node = Node("q", context=ros_context, parameter_overrides=[Parameter("rate_hz", value=0.0)])
    with pytest.raises(InvalidParameterValueException):
        declare(node, SPECS, Cfg)
    node.destroy_node()


def test_an_empty_list_default_reads_as_empty_and_takes_an_override(ros_context):
    specs = [ParamSpec("names", [], "boat names, empty by default")]

    @dataclass(frozen=True)
    class Names:
        names: list

    node = Node("r", context=ros_context)
    assert declare(node, specs, Names) == Names([])
    node.destroy_node()
    node = Node("s", context=ros_context, parameter_overrides=[Parameter("names", value=["a"])])
    assert declare(node, specs, Names) == Names(["a"])
    node.destroy_node()


def test_an_empty_list_overrides_a_list_default(ros_context):
    """rclpy types an empty start-up list as a byte array; a string list takes it all the same."""
    specs = [ParamSpec("names", ["teacher"], "teacher boats", read_only=True)]

    @dataclass(frozen=True)
    class Names:
        names: list

    for value in ([], ["a"]):
        node = Node("t", context=ros_context, parameter_overrides=[Parameter("names", value=value)])
        assert declare(node, specs, Names) == Names(value)
        node.destroy_node()


@pytest.mark.parametrize("name, value, words", [
    ("rate_hz", 2, "expected a double (a number with a point: 2.0, not 2), got int 2"),
    ("rate_hz", "abc", "expected a double (a number with a point: 2.0, not 2), got str 'abc'"),
    ("m", 2.5, "expected an integer, got float 2.5"),
    ("flag", "yes", "expected a bool (true or false), got str 'yes'"),
    ("boats", 3, "expected a list of strings ([a, b]), got int 3"),
])
def test_a_start_up_value_of_the_wrong_type_is_refused_in_one_line(ros_context, name, value, words):
    node = Node("t", context=ros_context, parameter_overrides=[Parameter(name, value=value)])
    with pytest.raises(InvalidParameterValueException) as error:
        declare(node, SPECS, Cfg)
    assert words in str(error.value) and name in str(error.value) and "\n" not in str(error.value)
    node.destroy_node()
