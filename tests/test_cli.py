"""The cpgwalk command line: passive, passive-walk, closed-loop, bench, and its errors:
exit codes, one-line messages, output paths checked before computation, results
printed before the plot (as a user runs it, or in-process through main())."""

import json
import os
import time

import numpy as np
import pytest

from helpers import cli


def one_line(err):
    """The single stderr line of a refused argument (no usage text, no traceback)."""
    lines = err.splitlines()
    assert len(lines) == 1 and 'Traceback' not in err, err
    return lines[0]


def test_passive_json_has_the_documented_keys(cpgwalk):
    r = cpgwalk('passive', '--slope', '2.6e-3', '--hip-stiffness', '10', '--json')
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    for key in ('walks', 'reason', 'T', 'S', 'v', 'f', 'multipliers', 'strides_to_converge'):
        assert key in d
    assert d['walks'] is True
    # the paper's f_PDW at K_h = 10 is 2.0 1/s (Sect. 3.1)
    assert abs(d['f'] - 2.0) < 0.01, d['f']
    mu = d['multipliers']
    assert mu == sorted(mu, reverse=True) and mu[0] < 1.0


@pytest.mark.slow
def test_passive_prints_strides_and_writes_a_plot(cpgwalk, tmp_path):
    png = tmp_path / 'gait.png'
    r = cpgwalk('passive', '--hip-stiffness', '5', '--plot', str(png))
    assert r.returncode == 0, r.stderr
    assert 'stride' in r.stdout and 'Floquet multipliers' in r.stdout
    assert png.stat().st_size > 10000
    assert png.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_passive_says_why_there_is_no_gait(cpgwalk):
    r = cpgwalk('passive', '--slope', '4e-4', '--json')
    assert r.returncode == 1
    d = json.loads(r.stdout)
    assert d['walks'] is False and d['reason'] and d['T'] is None


def test_bad_values_give_a_clear_error_and_no_traceback(cpgwalk):
    r = cpgwalk('passive', '--slope', 'nan')
    assert r.returncode == 2 and '--slope = nan is not finite' in r.stderr
    assert len(r.stderr.splitlines()) == 1, r.stderr
    r = cpgwalk('passive', '--slope', '0.5')
    assert r.returncode == 2 and 'slope = 0.5 is out of range' in r.stderr
    r = cpgwalk('passive', '--strides', '0')
    assert r.returncode == 2 and '--strides = 0 is out of range' in r.stderr
    assert 'Traceback' not in r.stderr


@pytest.mark.slow
def test_passive_walk_walks_prints_and_plots(cpgwalk, tmp_path):
    png = tmp_path / 'walk.png'
    r = cpgwalk('passive-walk', '--strides', '5', '--plot', str(png))
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith('stride')]
    assert len(lines) == 5
    assert os.path.getsize(png) > 10000
    assert r.stderr == ''


def test_demo_is_the_old_name_of_passive_walk_and_says_so(capsys, tmp_path):
    code, out, err = cli(capsys, 'demo', '--strides', '1', '--plot', tmp_path / 'd.pdf')
    assert code == 0
    assert err.splitlines() == ['cpgwalk: note: `cpgwalk demo` is now `cpgwalk passive-walk` '
                                '(scripts/demo runs the node graph)']
    assert out.count('\nstride ') == 1 and (tmp_path / 'd.pdf').read_bytes()[:4] == b'%PDF'


@pytest.mark.graph          # its graph and bag parts start the node graph
def test_bench_quick_prints_a_table_with_ratios(cpgwalk):
    r = cpgwalk('bench', '--quick', '--json', timeout=900)
    assert r.returncode == 0, r.stderr
    d = json.loads(r.stdout)
    for case in d['passive']:
        ours = [row for row in case['rows'] if row['method'].startswith('cpgwalk')]
        base = [row for row in case['rows'] if row['method'].startswith('scipy')]
        assert ours and base
        # accuracy, not speed, is what a test can check: every tolerance of ours lands
        # within 1e-3 of the tight reference
        assert all(row['err'] < 1e-3 for row in ours), ours
        # the baseline's accuracy was matched by one of ours, which gives the ratio
        assert all('ratio' in row for row in base)
    loop = d['closed_loop']['rows']
    methods = {row['method'] for row in loop}
    assert methods == {'cpgwalk continuous', 'cpgwalk sampled', 'scipy continuous'}
    for row in loop:       # relative errors of T, S, eta against the tight reference
        assert max(row['T'], row['S'], row['eta']) < 1e-3, row
    sampled = [row for row in loop if row['method'] == 'cpgwalk sampled']
    assert all(row['model_diff']['T'] < 1e-3 for row in sampled)
    graph = d['graph']
    assert set(graph['lockstep']['cpu_share']) == {'walker_sim', 'cpg_left', 'cpg_right',
                                                   'monitor'}
    lat = graph['realtime']['latency_ms']
    assert lat['round_trip_p50'] <= lat['round_trip_p99']
    assert d['bag']['dropped'] == 0


@pytest.mark.parametrize('args, message', [
    (['closed-loop', '--control-period', '0'],
     '--control-period = 0 is out of range; allowed: control_period > 0 s'),
    (['closed-loop', '--control-period', '-0.001'], 'allowed: control_period > 0 s'),
    (['closed-loop', '--rtol', '0'], '--rtol = 0 is out of range; allowed: 0 < rtol < 1e-2'),
    (['closed-loop', '--rtol', '0.5'], 'allowed: 0 < rtol < 1e-2'),
    (['closed-loop', '--until-converged', '-1'],
     '--until-converged = -1 is out of range; allowed: 0 < RTOL < 1'),
    (['closed-loop', '--until-converged', '0'], 'allowed: 0 < RTOL < 1'),
    (['closed-loop', '--duration', '-5'], '--duration = -5 is out of range; allowed: '
                                          '0 < duration <= 1e+07 s'),
    (['closed-loop', '--duration', '0'], 'allowed: 0 < duration <= 1e+07 s'),
    (['closed-loop', '--warmup', '-1'], '--warmup = -1 is out of range; allowed: warmup >= 0'),
    (['closed-loop', '--warmup', '0.0005'], '--warmup 0.0005 s is not a whole number of '
                                            'control periods (--control-period 0.001 s'),
    (['closed-loop', '--tau-c', '0.0505'], '--tau-c 0.0505 s is not a whole number of '
                                           'control periods (--control-period 0.001 s'),
    (['closed-loop', '--g-p', 'inf'], '--g-p = inf is not finite'),
    (['closed-loop', '--rtol', 'tight'], "--rtol = 'tight' is not a number"),
    (['passive', '--strides', '0'], '--strides = 0 is out of range; allowed: an integer >= 1'),
    (['passive-walk', '--strides', 'many'], "--strides = 'many' is not an integer"),
    (['passive', '--plot', 'x.txt'], "--plot = 'x.txt': matplotlib cannot write .txt files; "
                                     'allowed: a file name ending in '),
    (['passive-walk', '--plot', 'gait'], "--plot = 'gait' has no extension"),
    (['closed-loop', '--plot', 'run.csv'], 'matplotlib cannot write .csv files'),
    (['bag', 'plot', 'somebag', '--out', 'run.txt'], "--out = 'run.txt': matplotlib cannot "
                                                     'write .txt files'),
    (['bag', 'metrics', 'somebag', '--total-mass', '0'], '--total-mass = 0 is out of range'),
    (['closed-loop', '--coupling', 'both'], "invalid choice: 'both'"),
])
def test_bad_arguments_exit_2_with_one_line_naming_the_option(capsys, args, message):
    code, out, err = cli(capsys, *args)
    line = one_line(err)
    assert code == 2 and message in line, line
    assert out == ''


def test_plot_formats_are_the_ones_matplotlib_writes(capsys):
    _, _, err = cli(capsys, 'passive', '--plot', 'x.txt')
    for ext in ('.png', '.pdf', '.svg', '.eps'):
        assert ext in err
    assert '.pgf' not in err or __import__('shutil').which('xelatex')


def test_output_paths_are_checked_for_a_folder_to_write_into(capsys, tmp_path):
    a_file = tmp_path / 'plain.txt'
    a_file.write_text('x')
    cases = [(tmp_path / 'no' / 'such' / 'x.png', 'does not exist'),
             (a_file / 'x.png', 'is not a folder'),
             ('/proc/cpgwalk-test.png', 'cannot create a file in the folder /proc'),
             (tmp_path, 'is a folder')]
    for path, why in cases:
        for args in (['passive', '--plot', path], ['passive-walk', '--plot', path],
                     ['closed-loop', '--plot', path],
                     ['bag', 'plot', tmp_path, '--out', path]):
            code, out, err = cli(capsys, *args)
            assert code == 2 and why in one_line(err), (args, err)
        code, _, err = cli(capsys, 'bag', 'export', tmp_path, '--topic', '/t', '--csv',
                           str(path).replace('.png', '.csv'))
        assert code == 2 and why in one_line(err), err
    assert not list(tmp_path.glob('.cpgwalk-write-test-*'))     # the probe cleans up


@pytest.mark.skipif(os.geteuid() == 0, reason='root writes into read-only folders')
def test_an_unwritable_folder_is_refused(capsys, tmp_path):
    ro = tmp_path / 'ro'
    ro.mkdir()
    ro.chmod(0o500)
    try:
        code, _, err = cli(capsys, 'passive', '--plot', ro / 'x.png')
        assert code == 2 and 'cannot create a file in the folder' in one_line(err)
    finally:
        ro.chmod(0o700)


def test_a_bad_plot_path_costs_no_computation(capsys, tmp_path):
    # 1500 s of closed loop take minutes; the path is refused before any of it
    t0 = time.monotonic()
    code, out, err = cli(capsys, 'closed-loop', '--duration', '1500', '--json', '--plot',
                         tmp_path / 'gone' / 'slow.png')
    assert time.monotonic() - t0 < 2.0
    assert code == 2 and out == '' and 'does not exist' in one_line(err)


def _failing_plot(*args, **kwargs):
    raise OSError(28, 'No space left on device')


def test_results_are_printed_before_the_plot_so_a_failing_plot_loses_none(
        capsys, tmp_path, monkeypatch):
    from walker_sim import plots
    monkeypatch.setattr(plots, 'plot_closed_loop', _failing_plot)
    monkeypatch.setattr(plots, 'plot_passive', _failing_plot)
    png = tmp_path / 'x.png'
    code, out, err = cli(capsys, 'closed-loop', '--duration', '3', '--warmup', '1', '--json',
                         '--plot', png)
    assert code == 2
    d = json.loads(out)                     # the whole result reached stdout
    assert d['walks'] and d['T'] > 0 and d['strides'] and d['plot'] == str(png)
    line = one_line(err)
    assert '--plot %s: the plot could not be written' % png in line
    assert 'No space left on device' in line
    code, out, err = cli(capsys, 'passive', '--hip-stiffness', '10', '--plot', png)
    assert code == 2 and 'periodic gait' in out and 'Floquet multipliers' in out
    assert 'plot written' not in out and 'could not be written' in one_line(err)
    code, out, err = cli(capsys, 'passive-walk', '--strides', '2', '--plot', png)
    assert code == 2 and 'last stride:' in out and 'could not be written' in one_line(err)


def test_closed_loop_plot_shows_both_legs_and_the_run(tmp_path, capsys):
    svg = tmp_path / 'loop.svg'
    code, out, err = cli(capsys, 'closed-loop', '--duration', '2', '--warmup', '1',
                         '--plot', svg)
    assert code == 0, err
    text = svg.read_text()
    for label in ('right leg', 'left leg', 'K_h 10 N m/rad', 'g_p 19', 'tau_c 0.05 s',
                  'E_m [J/(kg m)]', 'eta [%]', 'T [s]', 'S [m]', 'v [m/s]'):
        assert label in text, label
    assert 'plot written to %s' % svg in out
