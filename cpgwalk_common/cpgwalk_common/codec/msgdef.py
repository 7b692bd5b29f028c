"""The ROS 2 ``.msg`` grammar, and message definitions in the concatenated ``ros2msg`` form.

One reading of a ``.msg`` line serves everything that needs one: the definitions a bag
stores (:func:`definition`, which follows the field types to their dependencies) and the
CDR layouts computed from a stored definition (:func:`parse_definition`, used by
:mod:`cpgwalk_common.codec.cdr`).

The grammar is rosidl's (``rosidl_adapter.parser``): a comment runs from the first ``#`` to
the end of the line; a line is ``TYPE REST``; when ``REST`` holds an ``=`` anywhere, the line
is a constant ``TYPE NAME=VALUE`` (no field, no bytes on the wire), else it is a field
``TYPE NAME [DEFAULT]``. A type is a primitive, ``string``/``wstring`` with an optional
``<=N`` bound, or a message (``Type`` in the same package, ``pkg/Type``, ``pkg/msg/Type``;
``Header`` alone means ``std_msgs/Header``), with an optional array suffix ``[N]`` (fixed),
``[]`` or ``[<=N]`` (a sequence).

The concatenated form, as rosbag2's ``local_message_definition_source`` writes it: the root
type's .msg text verbatim, then each dependency once, depth first in sorted order within
each message, after a separator line of 80 '=' and ``MSG: pkg/Type`` (the name as written
in the .msg file, a bare name prefixed with the current package). The .msg files come
from the ``share/<pkg>/msg`` folders on ``AMENT_PREFIX_PATH`` (the venv's ROS wheels and
the workspace install).
"""

import dataclasses
import os
import re
from typing import Dict, Iterator, List, Optional, Tuple

#: the primitive types of ROS 2 messages (their wire sizes are in codec.cdr)
PRIMITIVES = frozenset((
    'bool', 'byte', 'char', 'float32', 'float64', 'int8', 'uint8', 'int16', 'uint16',
    'int32', 'uint32', 'int64', 'uint64', 'string', 'wstring'))
SEPARATOR = '=' * 80
COMMENT = '#'
CONSTANT = '='

_ARRAY = re.compile(r'^(.*)\[([^\]]*)\]$')
_BOUND = re.compile(r'<=\d+$')


class DefinitionError(ValueError):
    """A message definition that does not follow the grammar; the text says where."""


@dataclasses.dataclass(frozen=True)
class Field:
    type: str               # a primitive, 'string', 'wstring' or 'pkg/Type'
    name: str
    array: Optional[str]    # None, 'fixed', 'seq' (unbounded or bounded)
    size: int = 0           # the length of a fixed array


def statements(text: str) -> Iterator[Tuple[str, str, bool]]:
    """(type as written, name, is a constant) of each field and constant line of a .msg
    text, in order (see the module docstring for the rule)."""
    for line in text.splitlines():
        line = line.split(COMMENT, 1)[0].strip()
        if not line:
            continue
        parts = line.split(None, 1)
        if len(parts) < 2:
            continue
        typ, rest = parts
        if CONSTANT in rest:
            yield typ, rest.split(CONSTANT, 1)[0].strip(), True
        else:
            yield typ, rest.split(None, 1)[0], False


def base_type(typ: str) -> Tuple[str, Optional[str], int]:
    """('float64', 'fixed', 3) for 'float64[3]': the element type (a string's bound
    dropped), whether it is an array ('fixed' or 'seq') and a fixed array's length."""
    array, size = None, 0
    m = _ARRAY.match(typ)
    if m:
        typ, bound = m.group(1), m.group(2)
        if bound.isdigit():
            array, size = 'fixed', int(bound)
        elif bound == '' or (bound.startswith('<=') and bound[2:].isdigit()):
            array = 'seq'
        else:
            raise DefinitionError('array type %r: the bound is not N, <=N or empty'
                                  % (typ + '[' + bound + ']'))
    return _BOUND.sub('', typ), array, size


def qualified(typ: str, pkg: str) -> str:
    """A message type as written in a .msg file of ``pkg``, with its package: 'Header' is
    'std_msgs/Header', a bare 'Type' is 'pkg/Type', 'other/Type' stays as written."""
    if typ == 'Header':
        return 'std_msgs/Header'
    if '/' not in typ:
        return '%s/%s' % (pkg, typ)
    return typ


def type_key(name: str) -> str:
    """'pkg/Type' for 'pkg/msg/Type' or 'pkg/Type': how types are keyed in a definition."""
    parts = name.split('/')
    return '%s/%s' % (parts[0], parts[-1])


def split_type(name: str):
    """('sensor_msgs', 'JointState') for 'sensor_msgs/msg/JointState' or
    'sensor_msgs/JointState'; ValueError for any other form."""
    parts = name.split('/')
    if len(parts) == 3 and parts[1] == 'msg':
        return parts[0], parts[2]
    if len(parts) == 2:
        return parts[0], parts[1]
    raise ValueError('not a message type name: %r (expected pkg/msg/Type)' % name)


def fields(text: str, pkg: str) -> List[Field]:
    """The fields of one .msg text of package ``pkg`` (constants left out), message types
    keyed 'pkg/Type'."""
    out = []
    for typ, name, constant in statements(text):
        if constant:
            continue
        typ, array, size = base_type(typ)
        if typ not in PRIMITIVES:
            typ = type_key(qualified(typ, pkg))
        out.append(Field(typ, name, array, size))
    return out


def field_types(text: str) -> List[str]:
    """The non-primitive field types of a .msg text, as written (array bounds stripped);
    constants (``uint8 OK=0``) are skipped."""
    out = []
    for typ, _, constant in statements(text):
        if constant:
            continue
        typ = base_type(typ)[0]
        if typ not in PRIMITIVES:
            out.append(typ)
    return out


def parse_definition(type_name: str, text: str) -> Dict[str, List[Field]]:
    """{'pkg/Type': [Field, ...]} for the root type (``type_name``, as 'pkg/msg/Type' or
    'pkg/Type') and every dependency in the concatenated ``ros2msg`` text."""
    root = type_key(type_name)
    sections = re.split(r'\n?^%s\s*$\n?' % SEPARATOR, text, flags=re.M)
    types = {root: fields(sections[0], root.split('/')[0])}
    for sec in sections[1:]:
        head, _, body = sec.partition('\n')
        m = re.match(r'^MSG:\s*(\S+)', head.strip())
        if not m:
            raise DefinitionError('a section of the definition of %s has no MSG: line'
                                  % root)
        name = type_key(m.group(1))
        types[name] = fields(body, name.split('/')[0])
    return types


def find_msg_file(pkg: str, typ: str, prefixes: Optional[List[str]] = None) -> str:
    prefixes = prefixes if prefixes is not None else \
        [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    for pre in prefixes:
        path = os.path.join(pre, 'share', pkg, 'msg', typ + '.msg')
        if os.path.isfile(path):
            return path
    raise FileNotFoundError('no definition of %s/msg/%s under AMENT_PREFIX_PATH (%d prefixes)'
                            % (pkg, typ, len(prefixes)))


def definition(type_name: str, prefixes: Optional[List[str]] = None,
               _cache: Dict[str, str] = {}) -> str:
    """The concatenated ros2msg definition of ``type_name`` (e.g. 'sensor_msgs/msg/JointState')."""
    key = type_name + '|' + repr(prefixes)
    if key in _cache:
        return _cache[key]
    pkg, typ = split_type(type_name)
    with open(find_msg_file(pkg, typ, prefixes)) as fh:
        text = fh.read()
    parts = [text]
    seen = set()

    def add_deps(text, pkg):
        deps = [qualified(dep, pkg) for dep in field_types(text)]
        for dep in sorted(set(deps)):
            if dep in seen:
                continue
            seen.add(dep)
            dpkg, dtyp = split_type(dep)
            with open(find_msg_file(dpkg, dtyp, prefixes)) as fh:
                dtext = fh.read()
            parts.append('\n%s\nMSG: %s\n%s' % (SEPARATOR, dep, dtext))
            add_deps(dtext, dpkg)

    add_deps(text, pkg)
    out = ''.join(parts)
    _cache[key] = out
    return out
