"""Nothing misconfigured runs quietly: parameter files, --set, node command lines."""

import os
import subprocess

import pytest

from helpers import ROOT, env_for, installed
from cpgwalk_common import exit_codes
from cpgwalk_common import params_file as overrides
from walker_sim.cli.run import graph_config

CONFIG = os.path.join(ROOT, 'config')


def _write(tmp_path, text, name='p.yaml'):
    path = tmp_path / name
    path.write_text(text)
    return str(path)


def test_every_shipped_parameter_file_checks_clean_and_the_bad_one_does_not():
    for name in ('paper_default', 'passive', 'speed_control', 'walker_params'):
        assert graph_config.check_params_file(os.path.join(CONFIG, name + '.yaml')) == []
    bad = graph_config.check_params_file(os.path.join(CONFIG, 'bad_params.yaml'))
    assert any('hip_stiffness = -3.0 is out of range' in p for p in bad)
    assert any("leg = 'middle' is not allowed" in p for p in bad)


def test_misspelled_nodes_keys_and_values_are_named_with_the_nearest_names(tmp_path):
    path = _write(tmp_path, 'cpg_rigth:\n  ros__parameters:\n    g_p: 19.0\n'
                            'cpg_left:\n  ros__parameters:\n    uo: 3.0\n    g_p: 1e9\n'
                            '/**:\n  ros__parameters:\n    use_sim_time: false\n'
                            '    control_period: 0.001\n')
    problems = graph_config.check_params_file(path)
    assert len(problems) == 3, problems
    assert "section 'cpg_rigth' is not a node of the graph; nearest: cpg_right" in problems[0]
    assert "declares no parameter 'uo'; nearest: u0" in problems[1]
    # rcl reads 1e9 as a double (PyYAML 1.1 would say a string): the range refuses it
    assert 'g_p = 1000000000.0 is out of range' in problems[2]
    sets = graph_config.check_sets(['walker_sim.nosuch=3', 'cpg_left.u0=1e-1',
                                    'cpg_right.u0=-inf', 'monitor.tau_c=0.05'])
    assert len(sets) == 2 and 'nosuch' in sets[0] and 'u0 = -inf is not finite' in sets[1]
    assert graph_config.parse_value('1e-1') == 0.1 and graph_config.parse_value('3') == 3
    assert graph_config.parse_value('true') is True and graph_config.parse_value('x') == 'x'


def test_cpgwalk_run_refuses_to_start_with_a_misconfigured_graph(cpgwalk, tmp_path):
    path = _write(tmp_path, 'cpg_rigth:\n  ros__parameters:\n    g_p: 19.0\n')
    r = cpgwalk('run', '--params', path)
    assert r.returncode == exit_codes.BAD_ARGUMENTS, r.stderr
    assert "'cpg_rigth' is not a node of the graph; nearest: cpg_right" in r.stderr
    assert 'graph connected' not in r.stdout + r.stderr and 'Traceback' not in r.stderr
    r = cpgwalk('run', '--set', 'walker_sim.nosuch=3', '--set', 'cpg_left.u0=nan')
    assert r.returncode == exit_codes.BAD_ARGUMENTS
    assert 'nosuch' in r.stderr and 'u0 = nan is not finite' in r.stderr
    bad = _write(tmp_path, 'monitor:\n  ros__parameters:\n    tau_c: [0.05\n', 'bad.yaml')
    r = cpgwalk('run', '--params', bad)
    assert r.returncode == exit_codes.BAD_ARGUMENTS
    assert 'bad.yaml: line 4, column 1' in r.stderr and 'not valid YAML' in r.stderr


def test_node_executables_print_their_parameters_with_help_and_refuse_bad_yaml(tmp_path,
                                                                               domain):
    exe = installed('cpg_controller', 'cpg')
    r = subprocess.run([exe, '--help'], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert 'g_p (float, default 19.0, live)' in r.stdout and 'tau_c' in r.stdout
    bad = _write(tmp_path, 'cpg:\n  ros__parameters:\n    u0: {1\n')
    env = env_for(domain)
    r = subprocess.run([exe, '--ros-args', '--params-file', bad], capture_output=True,
                       text=True, timeout=60, env=env)
    assert r.returncode == exit_codes.BAD_ARGUMENTS
    assert 'p.yaml: line 4' in r.stderr and 'Traceback' not in r.stderr


def test_undeclared_overrides_on_a_command_line_are_found(tmp_path):
    path = _write(tmp_path, 'cpg_right:\n  ros__parameters:\n    uo: 3.0\n    g_p: 19.0\n'
                            'cpg_left:\n  ros__parameters:\n    nosuch: 1\n')
    argv = ['cpg', '--ros-args', '-r', '__node:=cpg_right', '-p', 'g_pp:=3.0',
            '--params-file', path]
    lines = overrides.undeclared(argv, 'cpg_right', ['g_p', 'u0', 'g_d', 'leg'])
    assert lines == ['g_pp (from -p); did you mean g_p, g_d?',
                     'uo (from %s); did you mean u0?' % path]


@pytest.mark.graph
def test_a_bad_value_only_a_node_can_judge_is_a_bad_argument_too(cpgwalk):
    # tau_c must be a whole number of control periods: the CPG node's own check
    # (on every node that shares it: a tau_c on one CPG alone is refused before that)
    r = cpgwalk('run', *['--set=%s.tau_c=0.0505' % n for n in ('cpg_left', 'cpg_right',
                                                                 'monitor')],
                '--duration', '1', timeout=180)
    assert r.returncode == exit_codes.BAD_ARGUMENTS, r.stderr
    assert 'refused its parameters' in r.stderr
    assert 'not a whole number of control periods' in r.stderr
