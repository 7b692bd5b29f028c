"""The benchmark package's own pieces, without running a benchmark: the table layout, the
options and their errors, the dispatch of `cpgwalk bench`, and the helper that starts a
`cpgwalk run` (here a stand-in script in place of scripts/cpgwalk: no graph is started)."""

import argparse
import json
import os
import stat
import types

import pytest

from walker_sim import bench
from walker_sim.bench import graph_run, table


def test_a_table_lays_out_cells_as_printf_widths_would():
    cols = (table.Column('method', -8), table.Column('rtol', 7), table.Column('x', 6),
            table.Column('notes', 0, '  '))
    rows = [['ours', '%.0e' % 1e-6, '%.2fx' % 1.5, ''],
            ['a much longer name', '%.0e' % 1e-8, '%.2fx' % 12345.678, 'note'],
            ['short', 'nan']]
    got = table.lines(cols, rows)
    assert got == ['  %-8s %7s %6s  %s' % ('method', 'rtol', 'x', 'notes'),
                   '  %-8s %7.0e %5.2fx  %s' % ('ours', 1e-6, 1.5, ''),
                   '  %-8s %7.0e %5.2fx  %s' % ('a much longer name', 1e-8, 12345.678, 'note'),
                   '  %-8s %7s' % ('short', 'nan')]
    assert got[1].endswith('  ')            # an empty last cell keeps its separator
    assert table.lines(cols[:1], [], indent='')[0] == 'method  '


def _parser():
    p = argparse.ArgumentParser(prog='cpgwalk bench')
    bench.add_arguments(p)
    return p


def test_the_options_keep_their_names_defaults_and_errors(capsys):
    a = _parser().parse_args([])
    assert (a.target, a.duration, a.warmup, a.rt_priority, a.host_tool, a.repeat) == \
        ('integrator', None, 2.0, 80, 'auto', 1)
    assert not any((a.quick, a.no_graph, a.lockstep, a.passive, a.figures, a.json,
                    a.baseline, a.realtime_check)) and a.bag is None and a.keep is None
    a = _parser().parse_args(['realtime', '--duration', '3', '--repeat', '2'])
    assert (a.target, a.duration, a.repeat) == ('realtime', 3.0, 2)
    for argv, message in ((['--duration', 'x'], "--duration = 'x' is not a number; allowed: "
                                                "a finite number"),
                          (['--warmup', 'inf'], '--warmup = inf is not finite'),
                          (['--repeat', '0'], '--repeat = 0 is out of range; allowed: an '
                                              'integer >= 1'),
                          (['--repeat', '1.5'], "--repeat = '1.5' is not an integer")):
        with pytest.raises(SystemExit):
            _parser().parse_args(argv)
        assert message in capsys.readouterr().err


@pytest.mark.parametrize('argv, module', [
    ([], 'suite'), (['--bag', 'x'], 'suite'), (['--lockstep'], 'lockstep'),
    (['--passive'], 'passive'), (['--stepper'], 'stepper'), (['--figures'], 'figures'),
    (['realtime', '--lockstep'], 'realtime'), (['robustness', '--quick'], 'robustness'),
    (['robustness', '--whole', '--quick'], 'robustness_whole')])
def test_run_hands_the_arguments_to_the_benchmark_they_name(monkeypatch, argv, module):
    import importlib
    mod = importlib.import_module('walker_sim.bench.' + module)
    seen = []
    monkeypatch.setattr(mod, 'main', lambda args: seen.append(args) or 7)
    args = _parser().parse_args(argv)
    assert bench.run(args) == 7 and seen == [args]


def test_a_result_is_one_json_object_with_json_and_the_table_without(capsys):
    from walker_sim.bench.table import emit
    res = {'rows': [{'x': float('nan'), 'n': 3}]}
    emit(res, types.SimpleNamespace(json=True), lambda r: print('table'))
    assert json.loads(capsys.readouterr().out) == {'rows': [{'x': None, 'n': 3}]}
    emit(res, types.SimpleNamespace(json=False), lambda r: print('table', len(r['rows'])))
    assert capsys.readouterr().out == 'table 1\n'


def _stand_in(tmp_path, monkeypatch, code, stdout):
    """A scripts/cpgwalk that writes its arguments to argv.txt and its ROS_DOMAIN_ID to
    domain.txt, prints ``stdout`` and exits with ``code``."""
    script = tmp_path / 'scripts' / 'cpgwalk'
    script.parent.mkdir()
    script.write_text('#!/bin/sh\nprintf "%%s\\n" "$@" > %s/argv.txt\necho "$ROS_DOMAIN_ID" '
                      '> %s/domain.txt\necho \'%s\'\necho oops >&2\nexit %d\n'
                      % (tmp_path, tmp_path, stdout, code))
    script.chmod(script.stat().st_mode | stat.S_IEXEC)
    monkeypatch.setenv('CPGWALK_ROOT', str(tmp_path))
    monkeypatch.setenv('ROS_DOMAIN_ID', '17')


def test_graph_run_starts_cpgwalk_run_and_returns_its_json(tmp_path, monkeypatch):
    _stand_in(tmp_path, monkeypatch, 0, json.dumps({'deadline_misses': 0}))
    code, res = graph_run.graph_run('lockstep', 3, 1, ['--composed'], record='/x/bag')
    assert code == 0 and res == {'deadline_misses': 0}
    argv = (tmp_path / 'argv.txt').read_text().split('\n')[:-1]
    assert argv == ['run', '--mode', 'lockstep', '--duration', '3.0',
                    '--set', 'walker_sim.warmup=1.0', '--set', 'walker_sim.max_miss_fraction=1.0',
                    '--json', '--composed', '--record', '/x/bag']
    # not watched: the run finds a free domain itself
    assert (tmp_path / 'domain.txt').read_text().strip() == ''


def test_graph_run_refuses_an_exit_code_it_was_not_told_to_accept(tmp_path, monkeypatch):
    _stand_in(tmp_path, monkeypatch, 5, json.dumps({'deadline_misses': 9}))
    with pytest.raises(RuntimeError, match=r'run --mode realtime .* failed \(5\): oops'):
        graph_run.graph_run('realtime', 3, 1)
    assert graph_run.graph_run('realtime', 3, 1, accept=(0, 5)) == (5, {'deadline_misses': 9})
    keep = str(tmp_path / 'timing')
    assert graph_run.graph_run('realtime', 3, 1, accept=None, log_base=keep)[0] == 5
    assert os.path.isfile(keep + '.json') and open(keep + '.log').read() == 'oops\n'


def test_graph_run_without_a_result_is_an_error_whatever_the_exit_code(tmp_path, monkeypatch):
    _stand_in(tmp_path, monkeypatch, 3, '')
    with pytest.raises(RuntimeError, match=r'failed \(3\)'):
        graph_run.graph_run('lockstep', 3, 1, accept=None)


def test_no_benchmark_imports_the_command_line():
    import ast
    import pathlib
    here = pathlib.Path(bench.__file__).parent
    for path in here.glob('*.py'):
        for node in ast.walk(ast.parse(path.read_text())):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [node.module or ''] if isinstance(node, ast.ImportFrom) else [])
            assert not any(n.startswith('walker_sim.cli') for n in names), (path, names)


def test_robustness_bench_names_its_target():
    """`cpgwalk bench robustness --quick --json` parses (the run itself takes ~25 s of CPU:
    not a test; docs/benchmarks/robustness.md has its numbers)."""
    a = _parser().parse_args(['robustness', '--quick', '--json'])
    assert (a.target, a.quick, a.json) == ('robustness', True, True)


@pytest.mark.parametrize('argv', [['--whole'], ['realtime', '--whole'],
                                  ['integrator', '--whole', '--quick']])
def test_whole_is_refused_for_a_target_other_than_robustness(capsys, argv):
    """--whole belongs to `bench robustness`: elsewhere one line naming it, exit 2, and no
    benchmark runs."""
    assert bench.run(_parser().parse_args(argv)) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and '--whole' in err[0] and 'cpgwalk bench robustness' in err[0]


def test_the_whole_robustness_table_prints_both_runs_and_their_ratios(monkeypatch, capsys):
    """The whole-run benchmark on a stand-in of the command (the real one takes minutes:
    docs/benchmarks/robustness.md): both worker counts run, in order, on fresh folders,
    and the table and its ratios come from their times."""
    from walker_sim.bench import robustness_whole as rw
    seen, cpu = [], iter([0.0, 30.0, 30.0, 66.0])
    monkeypatch.setattr(rw, '_children_cpu', lambda: next(cpu))

    def fake(cmd, **kw):
        out = cmd[cmd.index('--out') + 1]
        seen.append((cmd[cmd.index('--workers') + 1], '--quick' in cmd, os.listdir(out)))
        meta = {'points': {'computed': 5, 'failed': 1}}
        return argparse.Namespace(returncode=0, stdout=json.dumps({'meta': meta}))
    monkeypatch.setattr(rw.subprocess, 'run', fake)
    res = rw.run(quick=True)
    assert seen == [('1', True, []), ('2', True, [])]
    assert [r['cpu_s'] for r in res['runs']] == [30.0, 36.0]
    assert res['cpu_2_over_1'] == pytest.approx(1.2)
    rw.show(res)
    out = capsys.readouterr().out
    assert 'robustness --quick' in out and '5 (1 failed)' in out and 'CPU 1.20' in out
