"""Bad input as a newcomer types it (issue 19): each is one line on stderr naming what was
typed and what is allowed, no traceback, and an exit code that means what the README's
table says (2 bad input, 4 nothing to connect to; never 1, which says the walker fell)."""

import time

import pytest

from cpgwalk_common import exit_codes
from helpers import cli


def one_line(err):
    """The single stderr line of a refused input (no usage text, no traceback)."""
    lines = err.splitlines()
    assert len(lines) == 1 and 'Traceback' not in err, err
    return lines[0]


# -- cpgwalk python ---------------------------------------------------------------------

def test_python_refuses_a_script_that_is_not_there_or_not_python(capsys, tmp_path):
    binary = tmp_path / 'bin.py'
    binary.write_bytes(bytes(range(256)))
    broken = tmp_path / 'broken.py'
    broken.write_text('x = (\n')
    cases = [([str(tmp_path / 'nosuch.py')], 'nosuch.py: no such file; allowed: a Python '
                                             'file'),
             ([str(tmp_path)], 'is a folder without __main__.py'),
             ([str(binary)], 'bin.py is not a Python script'),
             ([str(broken)], 'broken.py is not a Python script: line 1'),
             (['-m', 'no_such_module_19'], "-m no_such_module_19: no module named "
                                           "'no_such_module_19'"),
             (['-m'], 'python -m needs a MODULE'),
             (['-c', 'print(1)'], 'python -c is not supported')]
    for args, message in cases:
        code, out, err = cli(capsys, 'python', *args)
        line = one_line(err)
        assert code == exit_codes.BAD_ARGUMENTS and message in line, (args, line)
        assert out == ''


def test_python_runs_a_script_and_a_module_with_their_own_options(capsys, tmp_path,
                                                                  monkeypatch):
    script = tmp_path / 'echo_args.py'
    script.write_text('import sys\nprint(" ".join(sys.argv[1:]))\n')
    code, out, err = cli(capsys, 'python', str(script), '-x', '--y', 'z')
    assert code == 0 and out == '-x --y z\n', err
    monkeypatch.syspath_prepend(str(tmp_path))
    code, out, err = cli(capsys, 'python', '-m', 'echo_args', '-m', 'k')
    assert code == 0 and out == '-m k\n', err


# -- cpgwalk figures --scheduler --------------------------------------------------------

@pytest.mark.parametrize('address', ['tcp://:', 'tcp://host:port', 'tls://h:99999'])
def test_a_malformed_scheduler_address_is_refused_where_it_is_typed(capsys, address):
    code, out, err = cli(capsys, 'figures', '--scheduler', address)
    line = one_line(err)
    assert code == exit_codes.BAD_ARGUMENTS and line.startswith(
        "cpgwalk figures: error: --scheduler = %r; allowed: local, inline or" % address), line


def test_a_scheduler_nothing_answers_at_is_one_line_exit_4_in_seconds(cpgwalk, tmp_path):
    from walker_sim.cli.sweep_command import CONNECT_TIMEOUT
    t0 = time.monotonic()
    r = cpgwalk('figures', '--scheduler', 'tcp://127.0.0.1:1', '--only', '3', '--quick',
                '--out', str(tmp_path / 'figs'))
    wall = time.monotonic() - t0
    line = one_line(r.stderr)
    assert r.returncode == exit_codes.NOT_CONNECTED == 4, r.stderr
    assert line.startswith('cpgwalk: error: --scheduler tcp://127.0.0.1:1: nothing answers '
                           'there (no Dask scheduler within %g s)' % CONNECT_TIMEOUT), line
    assert r.stdout == ''
    assert CONNECT_TIMEOUT <= 10.0 and wall < CONNECT_TIMEOUT + 20.0, wall


def test_run_refuses_a_params_file_of_random_bytes_in_one_line(capsys, tmp_path):
    import random
    junk = tmp_path / 'bin.yaml'
    junk.write_bytes(bytes(random.Random(19).randrange(256) for _ in range(300)))
    code, out, err = cli(capsys, 'run', '--params', str(junk))
    line = one_line(err)
    assert code == exit_codes.BAD_ARGUMENTS and 'is not a text file' in line, line
    assert 'allowed: a YAML file' in line


# -- cpgwalk param: what is checked before any node is asked; the domain of the run -----

def test_param_set_refuses_what_the_schema_does_not_allow_in_the_users_words():
    from walker_sim.cli.commands.param import _Failed, _check_schema
    for value, why in ((-1, 'cpg_left.g_p = -1.0 is out of range'),
                       (float('inf'), 'cpg_left.g_p = inf is not finite'),
                       (1e308, 'cpg_left.g_p = 1e+308 is out of range'),
                       ('strong', "cpg_left.g_p = 'strong' is not a number")):
        with pytest.raises(_Failed) as e:
            _check_schema('/cpg_left', 'g_p', value)
        assert e.value.code == exit_codes.BAD_ARGUMENTS and why in str(e.value)
        assert 'CpgParams' not in str(e.value)
    _check_schema('/cpg_left', 'g_p', 20)         # allowed: left to the node
    _check_schema('/cpg_left', 'nosuch', -1)      # not declared: the node names the nearest
    _check_schema('/elsewhere', 'g_p', -1)        # not a node of our graph: its own schema


def test_the_domain_comes_from_ros_domain_id_else_from_the_one_running_run(tmp_path):
    import os
    import subprocess
    import sys
    from walker_sim.cli.run import run_state
    env = {run_state.STATE_DIR_ENV: str(tmp_path)}
    assert run_state.domain_to_use(env) == (0, 'ROS_DOMAIN_ID unset and no cpgwalk run of '
                                               'yours is running')
    path = run_state.write(17, '/logs', env)
    assert os.path.basename(path) == 'run-%d.json' % os.getpid()
    assert run_state.domain_to_use(env) == (17, 'that of the cpgwalk run of pid %d'
                                            % os.getpid())
    assert run_state.domain_to_use(dict(env, ROS_DOMAIN_ID=' 5 ')) == (5, 'from ROS_DOMAIN_ID')
    with pytest.raises(run_state.DomainError):
        run_state.domain_to_use(dict(env, ROS_DOMAIN_ID='five'))
    # a run that has ended (its pid gone) is not one: its file goes
    done = subprocess.run([sys.executable, '-c', 'import os; print(os.getpid())'],
                          capture_output=True, text=True)
    dead = run_state.write(23, '/logs', env, pid=int(done.stdout))
    assert run_state.domain_to_use(env)[0] == 17 and not os.path.exists(dead)
    # two alive: the user must choose
    sleeper = subprocess.Popen([sys.executable, '-c', 'import time; time.sleep(30)'])
    try:
        run_state.write(29, '/logs', env, pid=sleeper.pid)
        with pytest.raises(run_state.DomainError) as e:
            run_state.domain_to_use(env)
        assert 'several cpgwalk runs are on: domain 17' in str(e.value)
        assert 'domain 29' in str(e.value) and 'ROS_DOMAIN_ID=N' in str(e.value)
    finally:
        sleeper.kill()
        sleeper.wait()
    assert run_state.domain_to_use(env)[0] == 17
    run_state.remove(path)
    assert run_state.running(env) == []


# -- cpgwalk run: bounds from the nodes' schemas, in the options' names -----------------

@pytest.mark.parametrize('args, message', [
    (['run', '--duration', '1e9'], '--duration = 1e+09 is out of range; allowed: a positive '
                                   'number of seconds of closed-loop sim time, at most 1e+07'),
    (['run', '--set', 'walker_sim.duration=1e9'],
     '--set walker_sim.duration=1e9: walker_sim.duration = 1000000000.0 is out of range'),
    (['run', '--set', 'cpg_left.tau_c=0.1'],
     'tau_c differs between the nodes: cpg_left.tau_c = 0.1 (--set cpg_left.tau_c=0.1), '
     'cpg_right.tau_c = 0.05 ('),
    (['run', '--set', 'cpg_right.control_period=0.002', '--set',
      'cpg_left.control_period=0.002'], 'control_period differs between the nodes: '
                                        'walker_sim.control_period = 0.001 ('),
    (['run', '--set', 'walker_sim.stop_category=3'],
     '--set walker_sim.stop_category=3: walker_sim.stop_category = 3 is out of range; '
     'allowed: a finite int, 0 <= stop_category <= 1'),
    (['run', '--set', 'cpg_left.command_interface=can_bus'],
     "cpg_left.command_interface = 'can_bus' is not allowed; allowed: one of 'stamped', "
     "'ros2_control'"),
    (['run', '--set', 'cpg_right.effort_controller=2nd/ctrl'],
     "effort_controller = '2nd/ctrl' is not a valid ROS 2 controller name"),
    (['run', '--set', 'walker_sim.effort_controller={leg} hip'],
     "effort_controller = '{leg} hip' is not a valid ROS 2 controller name"),
    (['run', '--command-interface', 'can_bus'], "argument --command-interface: invalid "
                                                "choice: 'can_bus'"),
    (['run', '--set', 'cpg_left.command_interface=ros2_control'],
     "command_interface differs between the nodes: walker_sim.command_interface = "
     "'stamped' (default), cpg_left.command_interface = 'ros2_control' (--set "),
    (['closed-loop', '--g-p', '-1'], '--g-p = -1.0 is out of range; allowed: a finite float, '
                                     '0 <= g_p <= '),
    (['closed-loop', '--u0', '1e308'], '--u0 = 1e+308 is out of range'),
    (['passive', '--slope', '0.5'], '--slope = 0.5 is out of range'),
    (['passive', '--hip-stiffness', '-1'], '--hip-stiffness = -1.0 is out of range'),
])
def test_values_out_of_the_schemas_bounds_are_refused_in_the_options_names(capsys, args,
                                                                          message):
    code, out, err = cli(capsys, *args)
    line = one_line(err)
    assert code == exit_codes.BAD_ARGUMENTS and message in line, line
    for internal in ('Params.', 'Options.', 'Config.'):
        assert internal not in line
    assert out == ''


def test_the_run_duration_bound_is_walker_sims_own():
    from cpgwalk_common.schema import spec_map
    from walker_sim.cli.commands import run
    from walker_sim.node_options import SimNodeOptions
    assert run._LONGEST == spec_map(SimNodeOptions)['duration'].high == 1e7


# -- cpgwalk figures: --only deduplicated, the failed points explained ------------------

def _no_gait(x):
    from walker_sim.sweep.items import PointFailure
    if x > 1:
        raise PointFailure('fall: the walker fell at x = %g' % x)
    if x < 0:
        raise ValueError('a bug')
    return x


def _chain_step(state, x):
    return _no_gait(x), state


def test_the_failed_points_are_told_apart_by_kind(tmp_path):
    from walker_sim.cli import sweep_command as cmd
    from walker_sim.sweep.engine import Sweep
    from walker_sim.sweep.items import Chain
    with cmd._tallied(Sweep)(str(tmp_path), scheduler='inline', progress=False) as sweep:
        sweep.map(_no_gait, [{'x': 0.5}, {'x': 2.0}, {'x': -1.0}], label='grid')
        sweep.run([Chain(_chain_step, [{'x': 3.0}, {'x': 4.0}, {'x': 0.1}], label='chain',
                         stop_after=2)])
    kinds = {k: len(v) for k, v in sweep.failures.items()}
    assert kinds == {'no_gait': 3, 'skipped': 1, 'not_cached': 0, 'error': 1}
    assert sweep.totals['failed'] == sum(kinds.values())      # the bar's 'failed N'
    text = '\n'.join(cmd._failure_lines(sweep.failures))
    assert '3 failed: no stable gait there' in text and 'expected past the ends' in text
    assert 'e.g. grid at x = 2.0: fall: the walker fell at x = 2' in text
    assert '1 failed: skipped' in text and '1 failed: errors' in text
    assert 'error: ValueError: a bug' in text
    assert max(len(ln) for ln in text.splitlines()) < 100


def test_figures_only_3_3_makes_fig3_once(capsys, tmp_path, monkeypatch):
    from walker_sim.cli import sweep_command as cmd
    from walker_sim.paper import claims, figures
    made = []
    monkeypatch.setattr(cmd, '_interruptible', lambda: None)    # pytest keeps its signals
    monkeypatch.setattr(figures, 'make_figures',
                        lambda ctx, keys, table=None: made.append(keys) or [])
    monkeypatch.setattr(claims, 'claims_needs', lambda keys, quick, table=None: [])
    code, out, err = cli(capsys, 'figures', '--only', '3,3,4,3', '--scheduler', 'inline',
                         '--out', tmp_path, '--claim', 'f_cpg', '--claim', 'f_cpg')
    assert code == 0, err
    assert made == [['3', '4']]
    assert out.count('f_cpg') == 1


# -- more of the same: folders that cannot be written, CPUs that are not there ----------

def test_output_folders_are_checked_before_anything_starts(capsys, tmp_path):
    import os
    a_file = tmp_path / 'plain.txt'
    a_file.write_text('x')
    below = a_file / 'sub'
    cases = [(['figures', '--only', '3', '--out', a_file], '--out %s is a file' % a_file),
             (['figures', '--only', '3', '--out', tmp_path, '--cache', below],
              '--cache %s: %s is a file, so no folder can be made below it' % (below, a_file)),
             (['run', '--log-dir', below], '--log-dir %s: %s is a file' % (below, a_file)),
             (['run', '--record', below], '--record %s: %s is a file' % (below, a_file)),
             (['run', '--params', tmp_path], 'parameter file %s is not a regular file'
              % tmp_path),
             (['record', below], 'record %s: %s is a file' % (below, a_file))]
    if os.geteuid() != 0:
        locked = tmp_path / 'locked'
        locked.mkdir(mode=0o500)
        cases.append((['run', '--log-dir', locked / 'logs'], 'cannot write into %s' % locked))
    for args, message in cases:
        code, out, err = cli(capsys, *args)
        line = one_line(err)
        assert code == exit_codes.BAD_ARGUMENTS and message in line, (args, line)
        assert a_file.read_text() == 'x'
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ['plain.txt'] + (['locked'] if os.geteuid() != 0 else []))


def test_cpu_affinity_names_the_cpus_that_are_not_there(capsys):
    import os
    usable = sorted(os.sched_getaffinity(0))
    absent = max(usable) + 1
    code, out, err = cli(capsys, 'run', '--mode', 'realtime', '--cpu-affinity',
                         '%d' % absent)
    line = one_line(err)
    assert code == exit_codes.BAD_ARGUMENTS and line.endswith(
        '--cpu-affinity %d: CPU %d is not available here; allowed: CPUs of %s'
        % (absent, absent, ','.join(map(str, usable)))), line


@pytest.mark.skipif(not __import__('os').path.exists('/dev/full'), reason='no /dev/full')
def test_an_export_that_cannot_be_written_names_the_file(capsys, tmp_path):
    from test_bag_errors import write_walk
    walk = write_walk(tmp_path / 'walk', seconds=0.2)
    code, out, err = cli(capsys, 'bag', 'export', walk, '--topic', '/joint_states',
                         '--out', '/dev/full', '--force')
    assert code == exit_codes.BAD_ARGUMENTS
    assert one_line(err) == 'cpgwalk: error: /dev/full: No space left on device'


# -- cpgwalk closed-loop ----------------------------------------------------------------

def test_closed_loop_refuses_an_endless_duration_and_names_its_period_options(capsys):
    """--duration has walker_sim's own bound (1e300 ran for ever); a warm start that is not
    a whole number of control periods names the two options typed, not a field."""
    for text in ('1e300', '0', '-1', 'nan'):
        code, out, err = cli(capsys, 'closed-loop', '--duration', text)
        line = one_line(err)
        assert code == exit_codes.BAD_ARGUMENTS and '--duration' in line, (text, line)
        assert '0 < duration <= 1e+07 s' in line or 'not finite' in line, line
    code, out, err = cli(capsys, 'closed-loop', '--control-period', '0.003')
    line = one_line(err)
    assert code == exit_codes.BAD_ARGUMENTS, line
    assert '--warmup 20 s' in line and '--control-period 0.003 s' in line, line
    assert 'warmup =' not in line
