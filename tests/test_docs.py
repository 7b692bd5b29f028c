"""The documentation site: it builds without a warning, a broken internal link fails the
build, and the generated references follow the code (docs/_ext/cpgwalk_reference.py).

The reference tests are in-process (seconds); the site's build takes about 10 s of CPU (30 s
of wall time on this loaded 2-core host), the broken-link check a small site of its own.
"""

import argparse
import dataclasses
import importlib
import os
import re
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOCS = os.path.join(ROOT, 'docs')
sys.path.insert(0, os.path.join(DOCS, '_ext'))

import cpgwalk_reference as ref  # noqa: E402  (docs/_ext is not a package)

# the project's modules as the extension imports them (one place to repoint when they move)
param = importlib.import_module(ref.specs.__module__).param
node_main = ref.node_main


@dataclasses.dataclass(frozen=True)
class _Schema:
    """A schema made up for the test."""

    gain: float = param(2.0, '1/rad', 'A gain with a | in its text.', 0.0, 10.0,
                        low_open=True, live=True)
    label: str = param('a', '-', 'Which one.', choices=('a', 'b'))


@dataclasses.dataclass(frozen=True)
class _SchemaPlusOne(_Schema):
    """The same schema with one field more, as a change to the code would add it."""

    brand_new_limit: int = param(7, 'N m', 'A field added after the docs were written.',
                                 1, 100)


def _row(table: str, name: str) -> str:
    rows = [line for line in table.splitlines() if line.startswith('| `%s`' % name)]
    assert len(rows) == 1, table
    return rows[0]


def test_a_field_added_to_a_schema_appears_in_its_table():
    before = ref.param_table(_Schema)
    after = ref.param_table(_SchemaPlusOne)
    assert 'brand_new_limit' not in before
    row = _row(after, 'brand_new_limit')
    for cell in ('integer', '`7`', 'N m', '`[1, 100]`', 'read-only',
                 'A field added after the docs were written.'):
        assert cell in row, row
    gain = _row(after, 'gain')
    assert '`(0, 10]`' in gain and 'live' in gain and r'with a \| in' in gain
    assert "one of `a`, `b`" in _row(after, 'label')


def test_a_node_page_shows_what_the_node_declares(capsys):
    """The node -> schemas mapping is read from the node's own main(): a node that
    declares the extended schema gets its new row, plus the realtime settings every node
    declares, and its own defaults where it passes them."""
    def main(args=None):
        return node_main.run_node(lambda: None, 'fake_node', args=args,
                                  schemas=((_SchemaPlusOne, _SchemaPlusOne(gain=5.0)),))
    label, schemas = ref.node_schemas(main)
    assert label == 'fake_node'
    assert [cls.__name__ for cls, _ in schemas] == ['_SchemaPlusOne', 'RealtimeOptions']
    doc = ref.NodeDoc('walker_sim', 'fake_node', [('fake_node', [])], 'm:main', schemas)
    text = ref.node_section(doc)
    assert '| `brand_new_limit` |' in text and '| `rt_priority` |' in text
    assert '| `gain` | double | `5` |' in text            # the node's default, not 2.0
    assert capsys.readouterr().out == ''                  # --help printed nothing here


def test_every_node_of_the_graph_has_its_parameters_documented():
    nodes = ref.graph_nodes()
    names = {n for doc in nodes for n, _ in doc.names}
    assert {'walker_sim', 'cpg_left', 'cpg_right', 'monitor', 'recorder',
            'foxglove_bridge'} <= names
    text = ref.params_markdown(nodes)
    for doc in nodes:
        for cls, _ in doc.schemas:
            for f in dataclasses.fields(cls):
                assert '| `%s` |' % f.name in text, (doc.executable, cls.__name__, f.name)


def test_the_documented_schemas_are_those_cpgwalk_run_checks_files_against():
    """Two readings of what a node declares agree: its main()'s (the docs, --help) and
    the table `cpgwalk run` checks parameter files with (cli/graph_config.py)."""
    from walker_sim.cli.run.graph_config import NODE_SCHEMAS
    for doc in ref.graph_nodes():
        for name, _ in doc.names:
            if name in NODE_SCHEMAS:
                assert [c for c, _ in doc.schemas] == list(NODE_SCHEMAS[name]), name


def _subcommands(parser, path=()):
    """Every (sub)command path of an argparse parser, found without the generator."""
    out = []
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                out.append(path + (name,))
                out += _subcommands(sub, path + (name,))
    return out


def test_the_cli_page_has_every_subcommand_of_build_parser():
    parser = ref.build_parser()
    text = ref.cli_markdown(parser)
    paths = _subcommands(parser)
    assert ('bag', 'info') in paths and ('run',) in paths
    aliases = {('demo',)}                     # listed with passive-walk, not on its own
    for path in paths:
        title = '`cpgwalk %s`' % ' '.join(path)
        assert title in text or path in aliases, title
    assert 'Also accepted as: `cpgwalk demo`' in text
    for opt in ('--hip-stiffness', '--until-converged', '--record', '--per-message'):
        assert '`%s' % opt in text, opt


def test_an_option_added_to_the_parser_appears_on_the_cli_page():
    parser = ref.build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    p = sub.add_parser('brand-new', help='a subcommand added after the docs were written')
    p.add_argument('--knob', type=float, default=0.25, help='turn it')
    text = ref.cli_markdown(parser)
    assert '(cli-brand-new)=' in text and '`cpgwalk brand-new`' in text
    assert '`--knob KNOB`\n: turn it. Default: `0.25`.' in text


def _build(src, out, timeout=300):
    env = dict(os.environ, PYTHONDONTWRITEBYTECODE='1')
    return subprocess.run([sys.executable, '-m', 'sphinx', '-b', 'html', '-W',
                           '--keep-going', '-n', '-q', '-d', os.path.join(out, '.doctrees'),
                           src, out], capture_output=True, text=True, timeout=timeout,
                          env=env)


def test_scripts_docs_builds_the_site_without_a_warning(tmp_path):
    out = tmp_path / 'html'
    r = subprocess.run([os.path.join(ROOT, 'scripts', 'docs')], capture_output=True,
                       text=True, timeout=600,
                       env=dict(os.environ, CPGWALK_DOCS_OUT=str(out)))
    assert r.returncode == 0, r.stdout + r.stderr
    assert 'WARNING' not in r.stderr, r.stderr
    cli = (out / 'reference' / 'cli.html').read_text()
    assert 'cpgwalk bag info' in cli and 'cli-closed-loop' in cli
    params = (out / 'reference' / 'parameters.html').read_text()
    assert 'hip_stiffness' in params and 'cmd_timeout' in params
    claims = (out / 'science' / 'claims.html').read_text()
    with open(os.path.join(DOCS, 'figures', 'claims.md')) as fh:
        keys = [line.split('|')[1].strip() for line in fh if line.startswith('| ')][1:]
    assert len(keys) > 30 and all('<td><p>%s</p></td>' % k in claims for k in keys)
    assert (out / '_images' / 'fig6.png').exists()


def test_a_broken_internal_link_fails_the_build(tmp_path):
    """docs/conf.py's settings on a two-page site (without the generated references, so it
    takes seconds): a good link and anchor pass, a missing heading, page or label fail."""
    src = tmp_path / 'src'
    src.mkdir()
    (src / 'conf.py').write_text(
        'exec(open(%r).read())\n'
        'extensions = ["myst_parser"]\nhtml_static_path = []\n' % os.path.join(DOCS, 'conf.py'))
    (src / 'index.md').write_text('# Home\n\n```{toctree}\npage\n```\n\n'
                                  'Good: [it](page.md#a-heading), {doc}`page`.\n')
    (src / 'page.md').write_text('# Page\n\n## A heading\n\nText.\n')
    ok = _build(str(src), str(tmp_path / 'ok'))
    assert ok.returncode == 0, ok.stderr
    with open(src / 'page.md', 'a') as fh:
        fh.write('\nSee [it](index.md#no-such-heading), [that](nowhere.md) and '
                 '{ref}`no-such-label`.\n')
    r = _build(str(src), str(tmp_path / 'bad'))
    assert r.returncode != 0
    assert "local id not found in doc 'index': 'no-such-heading'" in r.stderr, r.stderr
    assert "'nowhere.md'" in r.stderr and "undefined label: 'no-such-label'" in r.stderr


def test_the_readme_links_to_files_that_exist():
    """README.md is not part of the site, so its relative links are checked here."""
    with open(os.path.join(ROOT, 'README.md')) as fh:
        text = fh.read()
    links = re.findall(r'\]\(([^)#\s]+)(?:#[^)]*)?\)', text)
    local = [link for link in links if '://' not in link]
    assert 'docs/figures/fig6.png' in local
    missing = [link for link in local if not os.path.exists(os.path.join(ROOT, link))]
    assert not missing, missing
    assert len(text.splitlines()) <= 300


#: how the project's own tracker is referred to ("issue 20", "the issue's item 2", "the
#: issue aimed for")
_TRACKER = re.compile(r"(?<![\w_])(?:[Ii]ssue(?:'s)? \d+|the issue(?:'s)?\b)")
#: an upstream project's bug named with its project is fine ("rmw_fastrtps issue 666")
_UPSTREAM = ('rmw_fastrtps', 'Fast DDS', 'Fast-DDS', 'rclpy', 'numba', 'Sphinx')


def _tracker_references(line):
    return [m.group(0) for m in _TRACKER.finditer(line)
            if not line[:m.start()].rstrip().endswith(_UPSTREAM)]


def _user_pages():
    for where, _, files in os.walk(DOCS):
        if '_build' in where.split(os.sep):
            continue
        for f in files:
            if f.endswith('.md'):
                yield os.path.join(where, f)
    yield os.path.join(ROOT, 'README.md')


def test_tracker_references_are_found_and_upstream_ones_are_not():
    assert _tracker_references('the robustness studies of issue 20 (the paper')
    assert _tracker_references("is the ros2_control work of the issue's item 2")
    assert _tracker_references('more than the third the issue aimed for')
    assert not _tracker_references('It looks like rmw_fastrtps issue 666 (a busy loop')
    assert not _tracker_references('a tissue 3 of the leg')


def test_the_user_docs_speak_of_the_project_not_of_its_issues():
    """A user reads what the project does; which issue asked for it belongs in the
    tracker and the commit messages."""
    found = []
    for path in _user_pages():
        with open(path) as fh:
            for n, line in enumerate(fh, 1):
                if _tracker_references(line):
                    found.append('%s:%d: %s' % (os.path.relpath(path, ROOT), n,
                                                line.strip()))
    assert not found, '\n'.join(found)
