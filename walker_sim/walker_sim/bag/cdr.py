"""CDR layouts of ROS 2 messages, from their ``ros2msg`` definitions, for decoding in bulk.

Most messages of this graph have the same byte layout every time: only primitives, or
strings and sequences whose contents never change on a topic (a JointState's names and its
three arrays of two, a header's empty ``frame_id``). For such a topic the offset of every
primitive field is the same in every message, so thousands of messages stacked as the rows
of one ``uint8`` array decode as numpy columns at once.

:func:`parse_definition` reads the concatenated definition rosbag2 stores (the root type,
then each dependency after a line of 80 ``=`` and ``MSG: pkg/Type``). :func:`layout_of`
walks one serialized message (plain CDR, little endian: the encapsulation rosbag2 and
rmw_fastrtps write) and returns a :class:`Layout`: every primitive field with its offset
and numpy type, in definition order and named as ``reader.flatten`` names them
(``header.stamp.sec``, ``position[1]``), and the byte ranges that describe the structure
(string lengths and contents, sequence lengths). Another message of the same length has
the same layout exactly when those ranges hold the same bytes (:meth:`Layout.matches`):
then every length prefix, and so every later offset, is the same.
"""

import dataclasses
import re
import struct
from typing import Dict, List, Optional, Tuple

import numpy as np

SEPARATOR = '=' * 80

#: primitive type -> (numpy dtype, size [bytes]); CDR aligns each to its size
PRIMITIVES = {
    'bool': ('?', 1), 'byte': ('u1', 1), 'char': ('u1', 1), 'uint8': ('u1', 1),
    'int8': ('i1', 1), 'int16': ('<i2', 2), 'uint16': ('<u2', 2), 'int32': ('<i4', 4),
    'uint32': ('<u4', 4), 'int64': ('<i8', 8), 'uint64': ('<u8', 8),
    'float32': ('<f4', 4), 'float64': ('<f8', 8)}

#: encapsulation header of plain CDR, little endian (OMG DDS-XTypes CDR_LE)
CDR_LE = b'\x00\x01'


class NotFixed(Exception):
    """The message cannot be decoded by a fixed layout (its type or encoding); the text
    says why. Callers fall back to decoding message by message."""


@dataclasses.dataclass(frozen=True)
class Field:
    type: str               # a primitive, 'string', 'wstring' or 'pkg/Type'
    name: str
    array: Optional[str]    # None, 'fixed', 'seq' (unbounded or bounded)
    size: int = 0           # the length of a fixed array


def _resolve(typ: str, pkg: str) -> str:
    if typ in PRIMITIVES or typ in ('string', 'wstring'):
        return typ
    if typ == 'Header':
        return 'std_msgs/Header'
    if '/' not in typ:
        return '%s/%s' % (pkg, typ)
    parts = typ.split('/')
    return '%s/%s' % (parts[0], parts[-1])


def _fields(text: str, pkg: str) -> List[Field]:
    out = []
    for line in text.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        tokens = line.split()
        if len(tokens) < 2:
            continue
        typ, name = tokens[0], tokens[1]
        if '=' in name or (len(tokens) > 2 and tokens[2].startswith('=')):
            continue                                 # a constant
        name = name.split('=', 1)[0]
        typ = re.sub(r'<=\d+$', '', typ)             # string<=N: a bounded string
        array, size = None, 0
        m = re.match(r'^(.*)\[(<=)?(\d*)\]$', typ)
        if m:
            typ = m.group(1)
            if m.group(3) and not m.group(2):
                array, size = 'fixed', int(m.group(3))
            else:
                array = 'seq'
        typ = re.sub(r'<=\d+$', '', typ)
        out.append(Field(_resolve(typ, pkg), name, array, size))
    return out


def parse_definition(type_name: str, text: str) -> Dict[str, List[Field]]:
    """{'pkg/Type': [Field, ...]} for the root type (``type_name``, as 'pkg/msg/Type' or
    'pkg/Type') and every dependency in the concatenated ``ros2msg`` text."""
    parts = type_name.split('/')
    root = '%s/%s' % (parts[0], parts[-1])
    types = {}
    sections = re.split(r'\n?^%s\s*$\n?' % SEPARATOR, text, flags=re.M)
    types[root] = _fields(sections[0], parts[0])
    for sec in sections[1:]:
        head, _, body = sec.partition('\n')
        m = re.match(r'^MSG:\s*(\S+)', head.strip())
        if not m:
            raise NotFixed('a section of the definition of %s has no MSG: line' % root)
        name = m.group(1).split('/')
        full = '%s/%s' % (name[0], name[-1])
        types[full] = _fields(body, name[0])
    return types


@dataclasses.dataclass
class Layout:
    """The layout of one message length: see the module docstring. Offsets count from the
    start of the serialized message (the 4-byte encapsulation header included)."""
    length: int
    names: List[str]
    dtypes: List[str]
    offsets: List[int]
    strings: Dict[str, Tuple[int, int]]          # name -> (offset, length) of a string
    structure: List[Tuple[int, int]]             # (offset, length) of the fixed bytes
    order: List[str]                             # every field, strings too, as flatten

    def matches(self, rows: np.ndarray) -> np.ndarray:
        """Per row of ``rows`` (N x length uint8): does it have this layout?"""
        ok = np.ones(len(rows), dtype=bool)
        first = self.reference
        for off, n in self.structure:
            ok &= (rows[:, off:off + n] == first[off:off + n]).all(axis=1)
        return ok

    def columns(self, rows: np.ndarray, names=None) -> Dict[str, np.ndarray]:
        """{field name: values of all rows} for the primitive fields (all, or ``names``)."""
        out = {}
        want = None if names is None else set(names)
        for name, dt, off in zip(self.names, self.dtypes, self.offsets):
            if want is not None and name not in want:
                continue
            size = np.dtype(dt).itemsize
            out[name] = np.ascontiguousarray(rows[:, off:off + size]).view(dt)[:, 0]
        return out

    def plan(self, names=None):
        """What to gather of each message to check its layout and decode ``names`` (all
        primitive fields if None): (byte positions, structure slices into them, {name:
        (start into them, dtype)})."""
        want = None if names is None else set(names)
        pos, struct_slices, fields = [], [], {}
        for off, n in self.structure:
            struct_slices.append((len(pos), n))
            pos.extend(range(off, off + n))
        for name, dt, off in zip(self.names, self.dtypes, self.offsets):
            if want is not None and name not in want:
                continue
            size = np.dtype(dt).itemsize
            fields[name] = (len(pos), dt)
            pos.extend(range(off, off + size))
        return np.array(pos, dtype=np.int64), struct_slices, fields

    def decode(self, sub: np.ndarray, plan):
        """(rows that have this layout, {name: column}) from ``sub``, the bytes at the
        plan's positions of N messages (N x len(positions))."""
        _, struct_slices, fields = plan
        ok = np.ones(len(sub), dtype=bool)
        ref = self.reference[plan[0]]
        for a, n in struct_slices:
            ok &= (sub[:, a:a + n] == ref[a:a + n]).all(axis=1)
        cols = {}
        for name, (a, dt) in fields.items():
            size = np.dtype(dt).itemsize
            cols[name] = np.ascontiguousarray(sub[:, a:a + size]).view(dt)[:, 0]
        return ok, cols

    def string_values(self) -> Dict[str, str]:
        """The constant strings (the same in every row that matches)."""
        return {k: bytes(self.reference[o:o + n]).decode('utf-8', 'replace')
                for k, (o, n) in self.strings.items()}


def layout_of(type_name: str, definition: str, data: bytes) -> Layout:
    """The :class:`Layout` of the serialized message ``data`` (see the module docstring).
    Raises :class:`NotFixed` for an encoding other than plain little-endian CDR, a
    ``wstring``, or bytes that do not fit the definition."""
    if len(data) < 4 or data[:2] != CDR_LE:
        raise NotFixed('encapsulation %s is not plain little-endian CDR'
                       % data[:2].hex() if len(data) >= 2 else 'message shorter than 4 bytes')
    types = parse_definition(type_name, definition)
    parts = type_name.split('/')
    root = '%s/%s' % (parts[0], parts[-1])
    names, dtypes, offsets, strings, structure, order = [], [], [], {}, [], []
    base = 4                                         # alignment counts from here
    pos = [base]

    def align(n):
        rel = pos[0] - base
        pos[0] = base + (rel + n - 1) // n * n

    def need(n):
        if pos[0] + n > len(data):
            raise NotFixed('the message is shorter than its definition says')

    def u32():
        align(4)
        need(4)
        v = struct.unpack_from('<I', data, pos[0])[0]
        structure.append((pos[0], 4))
        pos[0] += 4
        return v

    def primitive(typ, name):
        dt, size = PRIMITIVES[typ]
        align(size)
        need(size)
        names.append(name)
        order.append(name)
        dtypes.append(dt)
        offsets.append(pos[0])
        pos[0] += size

    def string(name):
        n = u32()
        need(n)
        if n == 0 or data[pos[0] + n - 1] != 0:
            raise NotFixed('string %s is not null-terminated' % name)
        strings[name] = (pos[0], n - 1)
        order.append(name)
        structure.append((pos[0], n))
        pos[0] += n

    def one(typ, name):
        if typ in PRIMITIVES:
            primitive(typ, name)
        elif typ == 'string':
            string(name)
        elif typ == 'wstring':
            raise NotFixed('wstring field %s' % name)
        else:
            fields = types.get(typ)
            if fields is None:
                raise NotFixed('no definition of %s in the schema' % typ)
            for f in fields:
                key = '%s.%s' % (name, f.name) if name else f.name
                if f.array is None:
                    one(f.type, key)
                elif f.type in ('uint8', 'byte', 'char'):
                    # decoded as one bytes object (one hex column), not element-wise
                    raise NotFixed('byte array %s' % key)
                else:
                    count = f.size if f.array == 'fixed' else u32()
                    for i in range(count):
                        one(f.type, '%s[%d]' % (key, i))

    one(root, '')
    if pos[0] != len(data):
        # CDR may pad the end to 4 or 8; anything more is not this definition
        if len(data) - pos[0] >= 8 or any(data[pos[0]:]):
            raise NotFixed('%d bytes past the end of the definition' % (len(data) - pos[0]))
    lay = Layout(len(data), names, dtypes, offsets, strings, _merge(structure + [(0, 4)]),
                 order)
    lay.reference = np.frombuffer(data, dtype=np.uint8).copy()
    return lay


def _merge(ranges):
    """Adjacent or overlapping (offset, length) ranges joined, sorted."""
    out = []
    for off, n in sorted(ranges):
        if out and off <= out[-1][0] + out[-1][1]:
            end = max(out[-1][0] + out[-1][1], off + n)
            out[-1] = (out[-1][0], end - out[-1][0])
        else:
            out.append((off, n))
    return out
