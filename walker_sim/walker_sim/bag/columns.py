"""Many messages of one CDR layout decoded at once: numpy over their stacked bytes.

A :class:`cpgwalk_common.codec.cdr.Layout` says where each primitive field of a message
lies and which bytes fix that layout (length prefixes, constant strings). Messages of the
same length stacked as the rows of one ``uint8`` array (N x length) are checked against
those bytes (:func:`matches`) and decoded as one numpy column per field
(:func:`columns`). :func:`plan` and :func:`decode` do the same from only the bytes they
need, gathered straight out of a decompressed MCAP chunk (``walker_sim.bag.bulk``).
"""

from typing import Dict

import numpy as np

from cpgwalk_common.codec.cdr import Layout


def reference(layout: Layout) -> np.ndarray:
    """The layout's reference message as a ``uint8`` array."""
    return np.frombuffer(layout.reference, dtype=np.uint8)


def matches(layout: Layout, rows: np.ndarray) -> np.ndarray:
    """Per row of ``rows`` (N x length uint8): does it have this layout?"""
    ok = np.ones(len(rows), dtype=bool)
    first = reference(layout)
    for off, n in layout.structure:
        ok &= (rows[:, off:off + n] == first[off:off + n]).all(axis=1)
    return ok


def columns(layout: Layout, rows: np.ndarray, names=None) -> Dict[str, np.ndarray]:
    """{field name: values of all rows} for the primitive fields (all, or ``names``)."""
    out = {}
    want = None if names is None else set(names)
    for name, dt, off in zip(layout.names, layout.dtypes, layout.offsets):
        if want is not None and name not in want:
            continue
        size = np.dtype(dt).itemsize
        out[name] = np.ascontiguousarray(rows[:, off:off + size]).view(dt)[:, 0]
    return out


def plan(layout: Layout, names=None):
    """What to gather of each message to check its layout and decode ``names`` (all
    primitive fields if None): (byte positions, structure slices into them, {name:
    (start into them, dtype)})."""
    want = None if names is None else set(names)
    pos, struct_slices, fields = [], [], {}
    for off, n in layout.structure:
        struct_slices.append((len(pos), n))
        pos.extend(range(off, off + n))
    for name, dt, off in zip(layout.names, layout.dtypes, layout.offsets):
        if want is not None and name not in want:
            continue
        size = np.dtype(dt).itemsize
        fields[name] = (len(pos), dt)
        pos.extend(range(off, off + size))
    return np.array(pos, dtype=np.int64), struct_slices, fields


def decode(layout: Layout, sub: np.ndarray, the_plan):
    """(rows that have this layout, {name: column}) from ``sub``, the bytes at the plan's
    positions of N messages (N x len(positions))."""
    positions, struct_slices, fields = the_plan
    ok = np.ones(len(sub), dtype=bool)
    ref = reference(layout)[positions]
    for a, n in struct_slices:
        ok &= (sub[:, a:a + n] == ref[a:a + n]).all(axis=1)
    cols = {}
    for name, (a, dt) in fields.items():
        size = np.dtype(dt).itemsize
        cols[name] = np.ascontiguousarray(sub[:, a:a + size]).view(dt)[:, 0]
    return ok, cols
