"""The cpgwalk command line: passive, demo, bench, and its errors (run as a user would)."""

import json
import os

import numpy as np
import pytest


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
    assert r.returncode == 2 and '--slope must be finite' in r.stderr
    r = cpgwalk('passive', '--slope', '0.5')
    assert r.returncode == 2 and 'slope = 0.5 is out of range' in r.stderr
    r = cpgwalk('passive', '--strides', '0')
    assert r.returncode == 2 and '--strides must be at least 1' in r.stderr
    assert 'Traceback' not in r.stderr


def test_demo_walks_prints_and_plots(cpgwalk, tmp_path):
    png = tmp_path / 'demo.png'
    r = cpgwalk('demo', '--strides', '5', '--plot', str(png))
    assert r.returncode == 0, r.stderr
    lines = [ln for ln in r.stdout.splitlines() if ln.startswith('stride')]
    assert len(lines) == 5
    assert os.path.getsize(png) > 10000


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
