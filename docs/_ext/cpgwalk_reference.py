"""Sphinx extension: the reference pages generated from the code itself.

Two pages are never written by hand, so that they cannot drift from the code:

* the command-line reference, from ``cpgwalk``'s own argparse parser: every subcommand
  (and nested ones such as ``bag info``) with its usage, help and each option with its
  help text, choices and default;
* the parameter reference of every node, from the ``param()`` schemas (frozen dataclasses)
  the node declares its ROS parameters from: name, type, default, unit, range, live or
  read-only, meaning.

At ``builder-inited`` the extension renders both as MyST Markdown into
``reference/generated/`` (git-ignored; a file is rewritten only when its text changed, so
incremental builds stay incremental), and the hand-written pages ``reference/cli.md`` and
``reference/parameters.md`` include them. A parameter or option added in the code appears
in the next build without any edit here.

Which schemas a node declares is not listed here: it is read from the node itself. Each
node executable's ``main()`` passes its schemas to ``node_main.run_node``, which hands them
(plus the realtime settings every node declares) to ``node_main.help_text`` for
``--help``; :func:`node_schemas` calls ``main(['--help'])`` with ``help_text`` intercepted,
so the table shows exactly what ``<exe> --help`` prints and the node declares. Which
executables make up the graph, and under which node names, comes from the orchestration
(``cpgwalk run``'s node list); the executable's ``main`` from the package's console-script
entry points.
"""

import argparse
import contextlib
import dataclasses
import importlib
import importlib.metadata
import io
import math
import os
import re
from typing import Any, Dict, Iterable, List, Optional, Sequence, Tuple

# ---------------------------------------------------------------------------------------
# The project's modules this extension reads (all of its imports of the project).
# ---------------------------------------------------------------------------------------
from walker_sim.cli.main import build_parser                 # cpgwalk's argparse parser
from cpgwalk_common.schema import specs                      # param() schema -> FieldSpecs
from cpgwalk_common.ros import node_main                     # run_node -> help_text(schemas)
from walker_sim.cli.run.plan import FOXGLOVE, NODES, RECORDER     # the graph's nodes
#: the packages whose console scripts are the node executables (their distribution names)
NODE_PACKAGES = ('walker_sim', 'cpg_controller')
# ---------------------------------------------------------------------------------------

#: where the pages are written, relative to the Sphinx source folder
OUT_DIR = os.path.join('reference', 'generated')
#: the width argparse formats usage lines to (independent of the terminal)
USAGE_WIDTH = 92


# -- Markdown helpers -------------------------------------------------------------------

_CODE_SPAN = re.compile(r'(`[^`]*`)')
_SPECIAL = re.compile(r'([\\*_\[\]<>|${}#~])')


def md_text(text: str, in_table: bool = False) -> str:
    """``text`` as literal Markdown: punctuation Markdown (and MyST's math, roles and
    tables) would read is escaped outside code spans; code spans in backticks are kept as
    code. In a table cell a ``|`` is escaped inside code spans too."""
    text = ' '.join(str(text).split())
    parts = []
    for i, part in enumerate(_CODE_SPAN.split(text)):
        if i % 2:
            parts.append(part.replace('|', r'\|') if in_table else part)
        else:
            parts.append(_SPECIAL.sub(r'\\\1', part))
    return ''.join(parts)


def md_code(value: str, in_table: bool = False) -> str:
    """``value`` as an inline code span (a backtick inside gets a longer fence)."""
    value = str(value)
    fence = '``' if '`' in value else '`'
    pad = ' ' if value.startswith('`') or value.endswith('`') else ''
    out = '%s%s%s%s%s' % (fence, pad, value, pad, fence)
    return out.replace('|', r'\|') if in_table else out


def slug(*parts: str) -> str:
    """A label: lower case, words joined by '-'."""
    return re.sub(r'[^a-z0-9]+', '-', '-'.join(parts).lower()).strip('-')


# -- the command-line reference ---------------------------------------------------------


@dataclasses.dataclass
class Command:
    """One (sub)command of the parser tree."""

    path: Tuple[str, ...]               # ('cpgwalk', 'bag', 'info')
    parser: argparse.ArgumentParser
    help: str = ''                      # the help its parent's subparsers give it
    aliases: Tuple[str, ...] = ()

    @property
    def label(self) -> str:
        return slug('cli', *self.path[1:]) if len(self.path) > 1 else 'cli-cpgwalk'


def _subparsers(parser) -> List[argparse._SubParsersAction]:
    return [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]


def walk_commands(parser, path: Tuple[str, ...] = ('cpgwalk',), help_text: str = '',
                  aliases: Tuple[str, ...] = ()) -> List[Command]:
    """Every command of the tree, depth first, parents before children; an alias
    (a second name for the same parser) is listed with its command, not on its own."""
    out = [Command(path, parser, help_text, aliases)]
    for action in _subparsers(parser):
        helps = {a.dest: a.help or '' for a in action._choices_actions}
        names: Dict[int, List[str]] = {}
        order: List[argparse.ArgumentParser] = []
        for name, sub in action.choices.items():
            if id(sub) not in names:
                names[id(sub)] = []
                order.append(sub)
            names[id(sub)].append(name)
        for sub in order:
            name, *alias = names[id(sub)]
            out += walk_commands(sub, path + (name,), helps.get(name, ''), tuple(alias))
    return out


def _formatter(parser) -> argparse.HelpFormatter:
    return argparse.HelpFormatter(parser.prog, width=USAGE_WIDTH)


def usage(parser) -> str:
    """The parser's usage line; a list of subcommands is shown as COMMAND (they are listed
    below it), so that the line wraps."""
    subs = _subparsers(parser)
    saved = [a.metavar for a in subs]
    for a in subs:
        a.metavar = a.metavar or 'COMMAND'
    try:
        fmt = _formatter(parser)
        fmt.add_usage(parser.usage, parser._actions, parser._mutually_exclusive_groups)
        return fmt.format_help().strip()
    finally:
        for a, m in zip(subs, saved):
            a.metavar = m


def _is_trivial_default(action) -> bool:
    d = action.default
    if d is None or d is argparse.SUPPRESS:
        return True
    if isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction,
                           argparse._HelpAction, argparse._VersionAction)):
        return True
    if isinstance(action, (argparse._AppendAction, argparse._CountAction)) and not d:
        return True
    return False


def option_entry(parser, action) -> Optional[str]:
    """One option (or positional argument) as a definition-list item; None if hidden."""
    if action.help is argparse.SUPPRESS or isinstance(action, argparse._SubParsersAction):
        return None
    fmt = _formatter(parser)
    if action.option_strings:
        term = fmt._format_action_invocation(action)
    else:                       # a positional: its name, its choices are listed below
        term = action.metavar if isinstance(action.metavar, str) else action.dest
    text = fmt._expand_help(action) if action.help else ''
    facts = []
    if isinstance(action.choices, range) and action.choices.step == 1:
        facts.append('an integer from %s to %s' % (action.choices.start,
                                                  action.choices.stop - 1))
    elif action.choices is not None:
        facts.append('choices: ' + ', '.join(md_code(c) for c in action.choices))
    if not _is_trivial_default(action):
        facts.append('default: ' + md_code(repr(action.default)
                                           if isinstance(action.default, str)
                                           else action.default))
    if action.nargs == '?' and action.option_strings and action.const is not None:
        facts.append('given without a value: ' + md_code(action.const))
    if action.required and action.option_strings:
        facts.append('required')
    if isinstance(action, argparse._AppendAction):
        facts.append('repeatable')
    body = md_text(text) if text else ''
    if body and body[-1] not in '.:;!?':
        body += '.'
    if facts:
        tail = '; '.join(facts)
        body = (body + ' ' if body else '') + tail[0].upper() + tail[1:] + '.'
    return '%s\n: %s\n' % (md_code(term), body or 'No description.')


def command_section(cmd: Command, level: int) -> str:
    parser = cmd.parser
    title = ' '.join(cmd.path)
    lines = ['(%s)=' % cmd.label, '%s %s' % ('#' * level, md_code(title)), '']
    if cmd.help:
        lines += [md_text(cmd.help[0].upper() + cmd.help[1:]) + '.', '']
    if cmd.aliases:
        lines += ['Also accepted as: %s.' % ', '.join(
            md_code(' '.join(cmd.path[:-1] + (a,))) for a in cmd.aliases), '']
    if parser.description and len(cmd.path) == 1:
        lines += [md_text(parser.description), '']
    lines += ['```text', usage(parser), '```', '']
    subs = _subparsers(parser)
    for action in subs:
        lines += ['Subcommands:', '']
        for a in action._choices_actions:
            child = slug('cli', *cmd.path[1:], a.dest)
            lines.append('- {ref}`%s <%s>`: %s' % (a.dest, child, md_text(a.help or '')))
        lines.append('')
    for group in parser._action_groups:
        entries = [e for e in (option_entry(parser, a) for a in group._group_actions
                               if not isinstance(a, argparse._HelpAction)) if e]
        if not entries:
            continue
        title = group.title or 'options'
        lines += ['**%s**' % md_text(title[0].upper() + title[1:]), '']
        if group.description:
            lines += [md_text(group.description), '']
        for e in entries:
            lines += [e]
    return '\n'.join(lines).rstrip() + '\n'


def cli_markdown(parser=None) -> str:
    """The whole command-line reference (Markdown, one section per command)."""
    parser = build_parser() if parser is None else parser
    commands = walk_commands(parser)
    out = ['<!-- generated by docs/_ext/cpgwalk_reference.py from build_parser(); do not '
           'edit -->', '']
    for cmd in commands:        # cpgwalk and its subcommands at one level, nested ones below
        out.append(command_section(cmd, min(2 + max(0, len(cmd.path) - 2), 6)))
    return '\n'.join(out)


# -- the parameter reference ------------------------------------------------------------

_ROS_TYPES = {float: 'double', int: 'integer', bool: 'bool', str: 'string'}


def _num(x) -> str:
    if isinstance(x, int):
        return str(x)
    if isinstance(x, float) and x.is_integer() and abs(x) < 1e15:
        return '%d' % x
    return '%g' % x


def range_text(spec) -> str:
    """The allowed values in interval notation: ``(0, 60]``, ``>= 1``, one of ..."""
    if spec.choices:
        return 'one of ' + ', '.join(md_code(c, True) for c in spec.choices)
    if spec.type is bool:
        return 'true, false'
    if spec.type is str:
        return 'a string'
    if spec.low is not None and spec.high is not None:
        text = '%s%s, %s%s' % ('(' if spec.low_open else '[', _num(spec.low),
                               _num(spec.high), ')' if spec.high_open else ']')
    elif spec.low is not None:
        text = '%s %s' % ('>' if spec.low_open else '>=', _num(spec.low))
    elif spec.high is not None:
        text = '%s %s' % ('<' if spec.high_open else '<=', _num(spec.high))
    else:
        text = 'any finite'
    if spec.nan_ok:
        text += ', or NaN (derived)'
    return md_code(text, True) if text[0] in '([<>' else md_text(text, True)


def default_text(value) -> str:
    if isinstance(value, bool):
        return md_code('true' if value else 'false', True)
    if isinstance(value, float) and math.isnan(value):
        return md_code('nan', True) + ' (derived)'
    if isinstance(value, str):
        return md_code(repr(value), True)
    return md_code(_num(value) if isinstance(value, float) else value, True)


def param_rows(cls, defaults=None) -> List[str]:
    """The table rows of one schema: name, type, default, unit, range, live, meaning."""
    rows = []
    for spec in specs(cls):
        value = spec.default if defaults is None else getattr(defaults, spec.name)
        rows.append('| %s | %s | %s | %s | %s | %s | %s |' % (
            md_code(spec.name, True), _ROS_TYPES.get(spec.type, spec.type.__name__),
            default_text(value), md_text(spec.unit, True), range_text(spec),
            'live' if spec.live else 'read-only', md_text(spec.meaning, True)))
    return rows


def param_table(cls, defaults=None) -> str:
    """One schema (a ``param()`` dataclass) as a Markdown table, with its defaults, or
    those of ``defaults`` (an instance holding the node's own defaults)."""
    head = ['| name | type | default | unit | range | live | meaning |',
            '|---|---|---|---|---|---|---|']
    return '\n'.join(head + param_rows(cls, defaults)) + '\n'


def _doc_line(cls) -> str:
    doc = (cls.__doc__ or '').strip().split('\n\n')[0]
    return ' '.join(doc.split())


def node_schemas(main) -> Tuple[str, Tuple[Tuple[type, Any], ...]]:
    """(label, ((dataclass, defaults or None), ...)) a node's ``main`` declares, read by
    running ``main(['--help'])`` with ``node_main.help_text`` intercepted."""
    seen = []
    original = node_main.help_text

    def capture(label, schemas):
        seen.append((label, tuple(schemas)))
        return original(label, schemas)
    node_main.help_text = capture
    try:
        with contextlib.redirect_stdout(io.StringIO()):
            main(['--help'])
    finally:
        node_main.help_text = original
    if not seen:
        raise RuntimeError('%s.%s(["--help"]) did not go through node_main.run_node'
                           % (main.__module__, main.__name__))
    return seen[0]


def _entry_points() -> Dict[Tuple[str, str], str]:
    """(package, executable) -> 'module:function' of the node packages' console scripts."""
    out = {}
    for dist in NODE_PACKAGES:
        try:
            eps = importlib.metadata.distribution(dist).entry_points
        except importlib.metadata.PackageNotFoundError:
            continue
        for ep in eps:
            if ep.group == 'console_scripts':
                out[(dist, ep.name)] = ep.value
    return out


@dataclasses.dataclass
class NodeDoc:
    """A node executable, the node names it runs as in the graph, what it declares."""

    package: str
    executable: str
    names: List[Tuple[str, List[str]]]           # (node name, fixed arguments)
    target: str                                  # 'module:function'
    schemas: Tuple[Tuple[type, Any], ...] = ()


def graph_nodes() -> List[NodeDoc]:
    """The graph's node executables (those ``cpgwalk run`` starts), with their schemas."""
    eps = _entry_points()
    docs: Dict[Tuple[str, str], NodeDoc] = {}
    # the loop's nodes, the plant first (NODES is in start order, the plant last)
    for name, pkg, exe, fixed in list(reversed(NODES)) + [RECORDER, FOXGLOVE]:
        key = (pkg, exe)
        if key not in docs:
            if key not in eps:
                raise RuntimeError('no console script %r in package %r (setup.py entry '
                                   'points; is the workspace built?)' % (exe, pkg))
            docs[key] = NodeDoc(pkg, exe, [], eps[key])
        docs[key].names.append((name, list(fixed)))
    for doc in docs.values():
        module, func = doc.target.split(':')
        main = getattr(importlib.import_module(module), func)
        doc.schemas = node_schemas(main)[1]
    return list(docs.values())


def node_section(doc: NodeDoc) -> str:
    names = ', '.join(md_code(n) + (' (%s)' % md_code(' '.join(f)) if f else '')
                      for n, f in doc.names)
    lines = ['(%s)=' % slug('params', doc.executable),
             '## %s' % md_code(doc.executable), '',
             'Executable %s of package %s (%s), started by `cpgwalk run` as %s. '
             '%s prints the same list.' % (
                 md_code(doc.executable), md_code(doc.package), md_code(doc.target), names,
                 md_code('install/%s/lib/%s/%s --help' % (doc.package, doc.package,
                                                          doc.executable))), '']
    for cls, defaults in doc.schemas:
        lines += ['### %s' % md_code(cls.__name__), '']
        where = '%s.%s' % (cls.__module__, cls.__qualname__)
        text = md_text(_doc_line(cls))
        lines += ['%s: %s' % (md_code(where), text or 'no description'), '']
        if defaults is not None:
            lines += ['The defaults are the node\'s own, %s, not the dataclass\'s.' % md_code(
                '%s.%s' % (type(defaults).__module__, _defaults_name(defaults))), '']
        lines += [param_table(cls, defaults)]
    return '\n'.join(lines).rstrip() + '\n'


def _defaults_name(defaults) -> str:
    """The module-level name of a defaults instance (e.g. PAPER_RUN), if it has one."""
    module = importlib.import_module(type(defaults).__module__)
    for name, value in vars(module).items():
        if value is defaults and name.isupper():
            return name
    return 'instance'


def params_markdown(nodes: Optional[Sequence[NodeDoc]] = None) -> str:
    """The whole parameter reference (Markdown, one section per node executable)."""
    nodes = graph_nodes() if nodes is None else nodes
    out = ['<!-- generated by docs/_ext/cpgwalk_reference.py from the nodes\' param() '
           'schemas; do not edit -->', '']
    for doc in nodes:
        out.append(node_section(doc))
    return '\n'.join(out)


# -- Sphinx -----------------------------------------------------------------------------


def write_if_changed(path: str, text: str) -> bool:
    """Write ``text`` to ``path`` unless it holds it already; True if written."""
    try:
        with open(path, encoding='utf-8') as fh:
            if fh.read() == text:
                return False
    except FileNotFoundError:
        pass
    os.makedirs(os.path.dirname(path), exist_ok=True)
    with open(path, 'w', encoding='utf-8') as fh:
        fh.write(text)
    return True


def generate(srcdir: str) -> List[str]:
    """Render both pages into ``srcdir/reference/generated``; the paths written."""
    out = os.path.join(srcdir, OUT_DIR)
    pages = {'cli.md': cli_markdown(), 'parameters.md': params_markdown()}
    return [p for p in (os.path.join(out, name) for name in pages)
            if write_if_changed(p, pages[os.path.basename(p)])]


def _on_builder_inited(app) -> None:
    from sphinx.util import logging
    log = logging.getLogger(__name__)
    for path in generate(str(app.srcdir)):
        log.verbose('cpgwalk_reference: wrote %s', path)


def setup(app) -> Dict[str, Any]:
    app.connect('builder-inited', _on_builder_inited)
    return {'version': '1', 'parallel_read_safe': True, 'parallel_write_safe': True}
