"""ROS adapter helpers: declare node parameters from a core dataclass's schema, and check
set requests against it. (ROS layer: imports rclpy; the cores never import this.)

Every field of a ``parameters.param`` dataclass becomes one ROS parameter whose
``ParameterDescriptor`` carries the meaning with the unit and the allowed values, and
``read_only`` unless the field is marked live. A float field is a DOUBLE parameter; an
exact integer for it (``ros2 param set /cpg_left u0 2``, or ``u0: 2`` in a parameter
file) is converted to a double first, as :func:`parameters.check_value` allows: at
declaration, and for set requests by a pre-set callback, so the parameter's type never
changes. Anything else (a string, a bool, NaN, out of range) is refused with the reason,
and the node keeps its values.
"""

import dataclasses
from typing import Dict, Tuple

from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
from rclpy.parameter import Parameter

from cpgwalk_common.schema import check_value, spec_map, specs


def descriptor(spec, read_only: bool = None, dynamic: bool = False,
               ranges: bool = True) -> ParameterDescriptor:
    """The ParameterDescriptor of one schema field (``ranges``: with its range)."""
    ro = (not spec.live) if read_only is None else read_only
    d = ParameterDescriptor(description=spec.describe(), read_only=ro)
    d.dynamic_typing = dynamic
    if spec.type is float:
        d.type = ParameterType.PARAMETER_DOUBLE
    elif spec.type is int:
        d.type = ParameterType.PARAMETER_INTEGER
    elif spec.type is bool:
        d.type = ParameterType.PARAMETER_BOOL
    elif spec.type is str:
        d.type = ParameterType.PARAMETER_STRING
    if ranges and spec.type in (float, int) and spec.low is not None \
            and spec.high is not None and not spec.nan_ok:
        # the range tools show (Foxglove, rqt, `ros2 param describe`); rcl checks it too.
        # An open end is our own check (the schema's), the range holds the closed one.
        if spec.type is float:
            d.floating_point_range = [FloatingPointRange(
                from_value=float(spec.low), to_value=float(spec.high), step=0.0)]
        else:
            d.integer_range = [IntegerRange(from_value=int(spec.low), to_value=int(spec.high),
                                            step=1)]
        d.additional_constraints = 'range %s' % spec.allowed()
    if spec.choices:
        d.additional_constraints = 'one of: %s' % ', '.join(spec.choices)
    return d


def declare(node, cls, prefix: str = '', skip=(), defaults=None) -> object:
    """Declare every field of dataclass ``cls`` on ``node`` and return the instance built
    from the declared values (overrides from --ros-args / params files included), after
    logging the values in effect.

    :param defaults: an instance of ``cls`` whose values are the node's defaults (None:
        the dataclass defaults).
    :raises ValueError: a value given at start-up is not allowed (says which and why).
    """
    values = {}
    floats = []
    owner = node.get_name() + ('.' + prefix.rstrip('.') if prefix else '')
    for spec in specs(cls):
        if spec.name in skip:
            continue
        name = prefix + spec.name
        default = spec.default if defaults is None else getattr(defaults, spec.name)
        # declared dynamically typed, writable and without its range, so that an integer
        # or out-of-range override can be read and judged with the schema's own words,
        # then fixed to its type and range (and read-only if not live)
        p = node.declare_parameter(name, default, descriptor(spec, read_only=False,
                                                             dynamic=True, ranges=False))
        # named as the user gave it (-p g_p:=..., a file's cpg_left: g_p:), not CpgParams.g_p
        values[spec.name] = check_value(spec, p.value, owner)
        node.set_descriptor(name, descriptor(spec), alternative_value=Parameter(
            name, value=values[spec.name]).get_parameter_value())
        if spec.type is float:
            floats.append(name)
    _float_names(node).update(floats)
    obj = cls(**values)
    node.get_logger().info('parameters in effect (%s): %s' % (cls.__name__, ', '.join(
        '%s%s = %r' % (prefix, k, v) for k, v in values.items())))
    return obj


def _float_names(node) -> set:
    """The node's float parameters; registers the int -> double pre-set callback once."""
    names = getattr(node, '_cpgwalk_float_params', None)
    if names is None:
        names = set()
        node._cpgwalk_float_params = names

        def to_double(params):
            out = []
            for p in params:
                if (p.name in names and p.type_ == Parameter.Type.INTEGER
                        and float(p.value) == p.value):
                    p = Parameter(p.name, Parameter.Type.DOUBLE, float(p.value))
                out.append(p)
            return out
        node.add_pre_set_parameters_callback(to_double)
    return names


def check_changes(obj, params, prefix: str = '') -> Tuple[object, str]:
    """Apply the ROS ``params`` to the dataclass instance ``obj`` if every one is allowed.

    Returns (new instance, '') or (None, reason). Names not belonging to ``obj`` are
    ignored (they are another schema's).
    """
    names = spec_map(obj)
    changes: Dict[str, object] = {}
    for prm in params:
        name = prm.name[len(prefix):] if prm.name.startswith(prefix) else None
        if name not in names:
            continue
        spec = names[name]
        try:
            value = check_value(spec, prm.value, prefix.rstrip('.'))   # as it was set
        except ValueError as e:
            return None, str(e)
        changes[name] = value
    if not changes:
        return obj, ''
    try:
        return dataclasses.replace(obj, **changes), ''
    except ValueError as e:
        return None, str(e)


def result(ok: bool, reason: str = '') -> SetParametersResult:
    return SetParametersResult(successful=ok, reason=reason)
