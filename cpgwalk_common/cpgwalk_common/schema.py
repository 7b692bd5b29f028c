"""Parameter schema shared by the pure cores (no ROS import).

Every core parameter is a field of a frozen dataclass declared with :func:`param`, which
records its unit, valid range and a one-sentence meaning next to its default. The ROS
adapters declare their ``ParameterDescriptor``s from this metadata, the CLIs print it, and
:func:`validate` checks a whole instance, naming the bad field, its value and what is
allowed.

This module lives in ``cpg_controller`` because ``walker_sim`` depends on
``cpg_controller`` and not the other way round, so both cores can share it.
"""

import dataclasses
import math
from typing import Any, Callable, Dict, Iterator, Optional, Tuple


def param(default: Any, unit: str, meaning: str, low: Optional[float] = None,
          high: Optional[float] = None, low_open: bool = False, high_open: bool = False,
          live: bool = False, choices: Optional[Tuple[str, ...]] = None,
          nan_ok: bool = False, convert=None):
    """Declare a dataclass field with its unit, range and meaning.

    :param default: default value (its Python type is the parameter's type).
    :param unit: SI unit, '-' for dimensionless.
    :param meaning: one sentence.
    :param low: smallest allowed value (None: unbounded).
    :param high: largest allowed value (None: unbounded).
    :param low_open: True when ``low`` itself is not allowed.
    :param high_open: True when ``high`` itself is not allowed.
    :param live: True when a running node may change it.
    :param choices: allowed values of a string parameter.
    :param nan_ok: NaN is allowed and means "derived from other fields" (see its meaning).
    :param convert: ``convert(value) -> value`` applied before the type check, for a
        parameter given in more than one form (a CPU list as 1, [0, 1] or '0,1').
    """
    meta = {'unit': unit, 'meaning': meaning, 'low': low, 'high': high,
            'low_open': low_open, 'high_open': high_open, 'live': live, 'choices': choices,
            'nan_ok': nan_ok, 'convert': convert}
    return dataclasses.field(default=default, metadata=meta)


@dataclasses.dataclass(frozen=True)
class FieldSpec:
    """What :func:`param` recorded about one field, plus its name and type."""

    name: str
    type: type
    default: Any
    unit: str
    meaning: str
    low: Optional[float]
    high: Optional[float]
    low_open: bool
    high_open: bool
    live: bool
    choices: Optional[Tuple[str, ...]]
    nan_ok: bool = False
    convert: Optional[Callable[[Any], Any]] = None

    def allowed(self) -> str:
        """Describe the allowed values in words, e.g. '0 < x <= 10'."""
        if self.choices:
            return 'one of ' + ', '.join(repr(c) for c in self.choices)
        if self.type is bool:
            return 'true or false'
        parts = []
        if self.low is not None:
            parts.append('%g %s' % (self.low, '<' if self.low_open else '<='))
        parts.append(self.name)
        if self.high is not None:
            parts.append('%s %g' % ('<' if self.high_open else '<=', self.high))
        rng = ' '.join(parts) if len(parts) > 1 else 'any finite value'
        text = 'a finite %s, %s' % (self.type.__name__, rng)
        return text + ', or NaN (derived)' if self.nan_ok else text

    def describe(self) -> str:
        """One line for a ParameterDescriptor or a --help text."""
        return '%s [%s]; allowed: %s' % (self.meaning, self.unit, self.allowed())


def specs(cls_or_obj) -> Iterator[FieldSpec]:
    """Yield the :class:`FieldSpec` of every field of a :func:`param` dataclass."""
    for f in dataclasses.fields(cls_or_obj):
        m = f.metadata
        typ = type(f.default)
        yield FieldSpec(f.name, typ, f.default, m.get('unit', '-'), m.get('meaning', ''),
                        m.get('low'), m.get('high'), m.get('low_open', False),
                        m.get('high_open', False), m.get('live', False), m.get('choices'),
                        m.get('nan_ok', False), m.get('convert'))


def spec_map(cls_or_obj) -> Dict[str, FieldSpec]:
    """Map field name to :class:`FieldSpec`."""
    return {s.name: s for s in specs(cls_or_obj)}


class ParamValueError(ValueError):
    """A value a field does not allow: ``WHERE = VALUE PROBLEM; allowed: ALLOWED``.

    ``where`` is the schema's own name for it (``CpgParams.tau_c``); a command line that
    knows how the user spelled it (``--tau-c``, ``cpg_left.tau_c``) says it with
    :meth:`named`."""

    def __init__(self, spec: 'FieldSpec', where: str, value: Any, problem: str):
        self.spec, self.where, self.value, self.problem = spec, where, value, problem
        self.name = spec.name
        super().__init__(self.named(where))

    def named(self, label: str) -> str:
        """The message with ``label`` where the schema's name was."""
        return '%s = %r %s; allowed: %s' % (label, self.value, self.problem,
                                            self.spec.allowed())


def check_value(spec: FieldSpec, value: Any, owner: str = '') -> Any:
    """Return ``value`` converted to the field's type, or raise :class:`ParamValueError`
    (a ValueError) saying why.

    An int is accepted for a float field when it converts exactly; a bool is never taken
    for a number; NaN and infinities are rejected.
    """
    where = '%s.%s' % (owner, spec.name) if owner else spec.name

    def bad(problem):
        return ParamValueError(spec, where, value, problem)
    if spec.convert is not None:
        value = spec.convert(value)
    if spec.type is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise bad('is not a number')
        if isinstance(value, int) and float(value) != value:
            raise bad('cannot be represented exactly as a float')
        value = float(value)
        if spec.nan_ok and math.isnan(value):
            return value
        if not math.isfinite(value):
            raise bad('is not finite')
    elif spec.type is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            else:
                raise bad('is not an integer')
    elif spec.type is bool:
        if not isinstance(value, bool):
            raise bad('is not a bool')
        return value
    elif spec.type is str:
        if not isinstance(value, str):
            raise bad('is not a string')
        if spec.choices and value not in spec.choices:
            raise bad('is not allowed')
        return value
    if spec.low is not None:
        if value < spec.low or (spec.low_open and value == spec.low):
            raise bad('is out of range')
    if spec.high is not None:
        if value > spec.high or (spec.high_open and value == spec.high):
            raise bad('is out of range')
    return value


def validate(obj) -> None:
    """Check every field of a :func:`param` dataclass instance; raise ValueError if bad.

    Converts exact ints in float fields in place (frozen dataclasses included), so that
    ``WalkerParams(hip_stiffness=10)`` holds the float 10.0.
    """
    owner = type(obj).__name__
    for spec in specs(obj):
        value = check_value(spec, getattr(obj, spec.name), owner)
        object.__setattr__(obj, spec.name, value)


def replace(obj, **changes):
    """Return a validated copy of ``obj`` with ``changes``; unknown names raise ValueError."""
    names = spec_map(obj)
    for k in changes:
        if k not in names:
            raise ValueError('%s has no parameter %r; known: %s'
                             % (type(obj).__name__, k, ', '.join(sorted(names))))
    return dataclasses.replace(obj, **changes)


def as_dict(obj) -> Dict[str, Any]:
    """The fields of ``obj`` as a plain dict (for JSON and parameter files)."""
    return {s.name: getattr(obj, s.name) for s in specs(obj)}
