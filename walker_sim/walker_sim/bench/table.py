"""The one table layout of the benchmarks: a header line, then one line per row.

A table is a list of :class:`Column` (its header, its width, the separator before it) and
rows of cells already formatted as text (``'%.2fx' % ratio``); every cell is padded to its
column's width, right-aligned, or left-aligned when the width is negative (as printf's
``%-15s``). A row may stop before the last column: it is printed up to its last cell. A
cell wider than its column is printed whole, so a formatted number keeps every digit.
"""

from typing import Callable, List, NamedTuple, Sequence


class Column(NamedTuple):
    head: str        # the header text
    width: int = 0   # the cells' width in characters; negative: left-aligned
    sep: str = ' '   # the text between this column and the one before it


def _line(columns: Sequence[Column], cells: Sequence[str], indent: str) -> str:
    out = [indent]
    for i, (col, cell) in enumerate(zip(columns, cells)):
        if i:
            out.append(col.sep)
        out.append(cell.ljust(-col.width) if col.width < 0 else cell.rjust(col.width))
    return ''.join(out)


def lines(columns: Sequence[Column], rows: Sequence[Sequence[str]],
          indent: str = '  ') -> List[str]:
    """The header line and one line per row, each starting with ``indent``."""
    return [_line(columns, [c.head for c in columns], indent)] + [
        _line(columns, row, indent) for row in rows]


def print_table(columns: Sequence[Column], rows: Sequence[Sequence[str]],
                indent: str = '  ') -> None:
    """Print :func:`lines` to stdout."""
    for text in lines(columns, rows, indent):
        print(text)


def emit(res: dict, args, show: Callable[[dict], None]) -> None:
    """A benchmark's result ``res`` on stdout: as one JSON object with ``--json``
    (``args.json``), else as ``show(res)`` prints it."""
    if getattr(args, 'json', False):
        import json
        from walker_sim.json_util import json_safe
        print(json.dumps(json_safe(res)))
    else:
        show(res)
