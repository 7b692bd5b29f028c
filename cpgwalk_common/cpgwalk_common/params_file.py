"""What a node was given on its command line, checked against what it declares (ROS layer,
no rclpy import).

rcl silently ignores a parameter override (``-p name:=value`` or a ``--params-file``
entry) that names no declared parameter: a misspelled ``uo:`` runs with the default u0.
These helpers read the overrides from the ``--ros-args`` part of the command line, so that
a node can say at start-up which of them it does not declare, with the nearest names; and
turn a YAML syntax error in a parameter file into one line with the file, line and column.

The file is read as rcl's own YAML parser (rcl_yaml_param_parser) reads it in one respect
that matters for bytes of unknown origin: anchors and aliases are refused (rcl: "Will not
support aliasing"), so a 25-line file cannot expand into millions of parameters (a file of
doubling aliases took a minute and 4 million entries to walk before), and nesting is
limited to :data:`MAX_DEPTH` levels (deeper, PyYAML's composer would exhaust Python's
recursion limit: a crash, not an error). Both are a :class:`ParamFileError` naming the
line.
"""

import difflib
import os
from typing import Dict, Iterable, List, Tuple

import yaml


#: the deepest nesting of mappings and lists a parameter file may have (rcl's own files
#: nest a few levels: node, ros__parameters, a dotted name's parts)
MAX_DEPTH = 64


class ParamFileError(ValueError):
    """A parameter file that cannot be read or parsed (the message names file:line:col)."""


class _Refused(yaml.YAMLError):
    """What :class:`_Loader` refuses (an alias, too deep a nesting), with its place."""

    def __init__(self, problem, mark):
        super().__init__(problem)
        self.problem, self.problem_mark = problem, mark


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader without aliases and with a bounded depth (module docstring)."""

    _depth = 0

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            raise _Refused('an alias (*%s): anchors and aliases are not supported, as in '
                           'rcl' % self.peek_event().anchor, self.peek_event().start_mark)
        self._depth += 1
        try:
            if self._depth > MAX_DEPTH:
                raise _Refused('nested more than %d levels deep' % MAX_DEPTH,
                               self.peek_event().start_mark)
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1


def ros_args(argv: Iterable[str]) -> List[str]:
    """The arguments inside ``--ros-args ... [--]`` sections of a command line."""
    out, inside = [], False
    for a in argv:
        if a == '--ros-args':
            inside = True
        elif a == '--' and inside:
            inside = False
        elif inside:
            out.append(a)
    return out


def params_files(argv: Iterable[str]) -> List[str]:
    """The ``--params-file`` paths of a command line's ROS arguments."""
    args = ros_args(argv)
    return [args[i + 1] for i, a in enumerate(args[:-1]) if a == '--params-file']


def load_params_file(path: str) -> dict:
    """A ROS 2 parameter file as a dict; :class:`ParamFileError` with file:line:col."""
    if os.path.isdir(path):
        raise ParamFileError('parameter file %s is a directory; allowed: a YAML file of '
                             'node_name: ros__parameters: ...' % path)
    try:
        with open(path, encoding='utf-8') as fh:
            data = yaml.load(fh, Loader=_Loader)
    except OSError as e:
        raise ParamFileError('parameter file %s cannot be read: %s' % (path, e.strerror))
    except UnicodeDecodeError as e:
        raise ParamFileError('parameter file %s is not a text file (byte %d is not UTF-8); '
                             'allowed: a YAML file of node_name: ros__parameters: ...'
                             % (path, e.start))
    except yaml.reader.ReaderError as e:      # a control character: binary, not text
        raise ParamFileError('parameter file %s is not a text file (character %d is #x%04x, '
                             'which YAML does not allow); allowed: a YAML file of node_name: '
                             'ros__parameters: ...' % (path, e.position, e.character
                                                       if isinstance(e.character, int)
                                                       else ord(e.character)))
    except _Refused as e:
        raise ParamFileError('parameter file %s: line %d, column %d: %s; allowed: a YAML file '
                             'of node_name: ros__parameters: ...' % (
                                 path, e.problem_mark.line + 1, e.problem_mark.column + 1,
                                 e.problem))
    except yaml.YAMLError as e:
        mark = getattr(e, 'problem_mark', None)
        where = ('line %d, column %d' % (mark.line + 1, mark.column + 1)) if mark else '?'
        what = getattr(e, 'problem', None) or str(e).splitlines()[0]
        raise ParamFileError('parameter file %s: %s: %s (not valid YAML)' % (path, where, what))
    if data is None:
        raise ParamFileError('parameter file %s holds no parameters (it is empty or only '
                             'comments); allowed: a YAML file of node_name: ros__parameters: '
                             '...' % path)
    if not isinstance(data, dict):
        raise ParamFileError('parameter file %s: expected a mapping of node names, each with '
                             'ros__parameters, got a %s' % (path, type(data).__name__))
    return data


def flatten(params: dict, prefix: str = '') -> Dict[str, object]:
    """Nested ``ros__parameters`` mappings to dotted names, as rcl reads them."""
    out = {}
    for key, value in params.items():
        name = prefix + str(key)
        if isinstance(value, dict):
            out.update(flatten(value, name + '.'))
        else:
            out[name] = value
    return out


def _matches(key: str, node_name: str) -> bool:
    key = key.lstrip('/')
    return key in ('**', node_name) or key.endswith('/' + node_name)


def file_overrides(data: dict, node_name: str) -> Dict[str, object]:
    """The parameters a parsed parameter file gives the node ``node_name``."""
    out = {}
    for key, section in data.items():
        if _matches(str(key), node_name) and isinstance(section, dict):
            params = section.get('ros__parameters')
            if isinstance(params, dict):        # anything else rcl refuses itself
                out.update(flatten(params))
    return out


def command_line_overrides(argv: Iterable[str], node_name: str) -> List[Tuple[str, str]]:
    """(name, where) of every parameter override the node's command line gives it."""
    args = ros_args(argv)
    out = []
    for i, a in enumerate(args[:-1]):
        nxt = args[i + 1]
        if a in ('-p', '--param') and ':=' in nxt:
            out.append((nxt.split(':=', 1)[0], '-p'))
        elif a == '--params-file':
            for name in file_overrides(load_params_file(nxt), node_name):
                out.append((name, nxt))
    return out


def parse_value(text: str):
    """A ``-p name:=value`` (or ``ros2 param set``) value as rcl reads it: an integer, a
    double (also 1e-1, inf, -inf, nan), true/false, else the text itself."""
    t = text.strip()
    try:
        return int(t, 10)
    except ValueError:
        pass
    try:
        return float(t)
    except ValueError:
        pass
    low = t.lower()
    if low in ('true', 'false'):
        return low == 'true'
    return t


def nearest(name: str, names: Iterable[str], n: int = 3, cutoff: float = 0.5) -> List[str]:
    """The declared names closest to a misspelled one (difflib's ratio at least
    ``cutoff``; 0: the ``n`` closest, however far)."""
    return difflib.get_close_matches(name, sorted(names), n=n, cutoff=cutoff)


def undeclared(argv: Iterable[str], node_name: str, declared: Iterable[str]) -> List[str]:
    """One line per override on the command line that names no declared parameter."""
    declared = set(declared)
    lines = []
    for name, where in command_line_overrides(argv, node_name):
        if name in declared or name.startswith('qos_overrides.'):
            continue
        near = nearest(name, declared)
        lines.append('%s (from %s)%s' % (name, where, '; did you mean %s?' % ', '.join(near)
                                         if near else ''))
    return lines
