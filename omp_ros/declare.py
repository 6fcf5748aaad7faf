"""
Declaring a node's parameters from the project's parameter table (omp_control.parameters).

Every parameter gets a descriptor with its type, unit and description and, for numbers, its
range, so that ``ros2 param describe`` tells what it is and ``set_parameters`` outside the
range is refused by rclpy, and with its default from the table: a parameters file names
only what differs. ``declare`` returns them validated, or raises ConfigError naming the first
missing or invalid one. A law parameter given by its old name (controller.mppi_samples) is
taken for its new one, with a warning in the node's log.
"""

from __future__ import annotations

import re

from omp_control.errors import ConfigError
from omp_control.parameters import ALL_PATH_KEYS, deprecation, PATH_KEYS, PATH_TYPE, Spec
from omp_control.registry import LAW, own_parameters
from rcl_interfaces.msg import (
    FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult)
from rclpy.exceptions import (InvalidParameterTypeException, InvalidParameterValueException,
                              ParameterUninitializedException)
from rclpy.node import Node
from rclpy.parameter import Parameter

KIND_WORDS = {'double': 'a number', 'integer': 'an integer', 'string': 'a string',
              'bool': 'true or false', 'double_array': 'a list of numbers',
              'string_array': 'a list of names'}
_TYPES = {
    'double': Parameter.Type.DOUBLE,
    'integer': Parameter.Type.INTEGER,
    'string': Parameter.Type.STRING,
    'bool': Parameter.Type.BOOL,
    'double_array': Parameter.Type.DOUBLE_ARRAY,
    'string_array': Parameter.Type.STRING_ARRAY,
}
ARRAYS = ('double_array', 'string_array')  # kinds whose ROS value is an array


def descriptor(spec: Spec) -> ParameterDescriptor:
    unit = f' [{spec.unit}]' if spec.unit else ''
    choices = f" (one of: {', '.join(spec.choices)})" if spec.choices else ''
    d = ParameterDescriptor(name=spec.name, type=_TYPES[spec.kind].value,
                            description=f'{spec.description}{unit}{choices}', read_only=False)
    if spec.kind == 'double' and spec.ros_low is not None and spec.high is not None:
        d.floating_point_range = [
            FloatingPointRange(from_value=float(spec.ros_low), to_value=float(spec.high), step=0.0)
        ]
    elif spec.kind == 'integer' and spec.low is not None and spec.high is not None:
        d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high), step=1)]
    elif spec.kind == 'double_array' and (spec.low is not None or spec.high is not None):
        d.additional_constraints = spec.interval  # ROS ranges bound single numbers only
    return d


def declare(node: Node, specs) -> dict:
    """
    Declare the parameters of ``specs`` (with their defaults) and return their values.

    The path type's keys follow path.type, the chosen law's own parameters controller.law.
    """
    specs, own = list(specs), []
    values = {}
    for spec in specs:
        values[spec.name] = _declare_one(node, spec)
        if spec is PATH_TYPE:
            for path_spec in PATH_KEYS[values[spec.name]]:
                values[path_spec.name] = _declare_one(node, path_spec)
        if spec.name == LAW:  # the chosen law's own parameters (omp_control.registry)
            own = list(own_parameters(values[spec.name]))
            for law_spec in own:
                values[law_spec.name] = _declare_one(node, law_spec)
    by_name = {s.name: s for s in specs + own} | {
        n: s for n, s in ALL_PATH_KEYS.items() if n in values}
    node.add_on_set_parameters_callback(lambda params: _check_update(params, by_name))
    return values


def _declare_one(node: Node, spec: Spec):
    default = _old_value(node, spec) if spec.old else None
    if default is None:
        default = spec.default
    if default is None:
        default = _TYPES[spec.kind]  # no default: the parameters file must give it
    elif spec.kind == 'double_array':
        default = [float(v) for v in default]
    elif spec.kind == 'string_array':
        default = list(default)
    try:
        node.declare_parameter(spec.name, default, descriptor(spec))
    except InvalidParameterTypeException as err:  # "... to 'abc' of type 'STRING', ..."
        given = re.search(r"to '(.*)' of type '(\w+)'", str(err))
        got = f'{given.group(1)} ({given.group(2).lower()})' if given else 'another type'
        raise ConfigError(spec.name, f'must be {KIND_WORDS[spec.kind]}, got {got}') from None
    except InvalidParameterValueException as err:  # "Invalid parameter value (7) for ..."
        given = re.search(r'value \((.*?)\) for parameter', str(err))
        got = given.group(1) if given else 'a value out of range'
        raise ConfigError(spec.name, f'must be {spec.interval}, got {got}') from None
    try:
        value = node.get_parameter(spec.name).value
    except ParameterUninitializedException:
        raise ConfigError(spec.name, 'missing value (give it in the parameters file)') from None
    if spec.kind in ARRAYS:
        value = list(value)
    return spec.check(value)


def _old_value(node: Node, spec: Spec):
    """Return the value given by the spec's old name (a warning in the log), or None."""
    try:
        node.declare_parameter(spec.old, _TYPES[spec.kind])
        value = node.get_parameter(spec.old).value
    except InvalidParameterTypeException:
        raise ConfigError(spec.old, f'must be {KIND_WORDS[spec.kind]}') from None
    except ParameterUninitializedException:
        value = None
    node.undeclare_parameter(spec.old)
    if value is not None:
        node.get_logger().warning(deprecation(spec))
    return value


def _check_update(params, specs: dict) -> SetParametersResult:
    """Refuse a new value that its spec rejects; the old value stays."""
    for p in params:
        spec = specs.get(p.name)
        if spec is None:
            continue
        try:
            spec.check(list(p.value) if spec.kind in ARRAYS else p.value)
        except ConfigError as err:
            return SetParametersResult(successful=False, reason=str(err))
    return SetParametersResult(successful=True)
