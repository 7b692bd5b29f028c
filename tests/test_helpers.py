"""The test helpers themselves: ROS domain leases never shared, within a process or across
processes, and given back; the xdist groups conftest derives."""

import os
import subprocess
import sys

import pytest

from helpers import domains


@pytest.fixture
def lock_dir(tmp_path, monkeypatch):
    """Leases in a folder of this test's own (the real ones are host-wide)."""
    monkeypatch.setattr(domains, 'LOCK_DIR', str(tmp_path))
    return tmp_path


def test_leases_differ_stay_in_range_and_go_round(lock_dir):
    a, b = domains.lease_domain(), domains.lease_domain()
    assert a.domain != b.domain
    assert all(domains.FIRST <= d <= domains.LAST for d in (a.domain, b.domain))
    assert domains.FIRST > 101       # above what `cpgwalk run` picks for itself (1..101)
    a.release()
    c = domains.lease_domain()
    assert c.domain not in (a.domain, b.domain)     # not the one just given back
    b.release()
    c.release()


def test_a_domain_another_process_holds_is_not_leased(lock_dir):
    n = domains.LAST - domains.FIRST + 1
    held = subprocess.Popen(
        [sys.executable, '-c', 'import sys; from helpers import domains; '
         'ls = [domains.lease_domain() for _ in range(%d)]; print("held", flush=True); '
         'sys.stdin.read()' % (n - 1)],
        env=dict(os.environ, CPGWALK_TEST_DOMAIN_DIR=str(lock_dir),
                 PYTHONPATH=os.pathsep.join([os.path.dirname(__file__),
                                             os.environ.get('PYTHONPATH', '')])),
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert held.stdout.readline() == 'held\n'
        mine = domains.lease_domain()        # the one the other process left free
        with pytest.raises(RuntimeError, match='no free ROS domain'):
            domains.lease_domain(timeout=0.0)
        mine.release()
    finally:
        held.stdin.close()
        held.wait(timeout=30)
    # the other process's leases went with it
    again = [domains.lease_domain() for _ in range(n)]
    assert sorted(x.domain for x in again) == list(range(domains.FIRST, domains.LAST + 1))
    for x in again:
        x.release()


def test_env_for_gives_the_domain_and_localhost_discovery():
    env = domains.env_for(150)
    assert env['ROS_DOMAIN_ID'] == '150' and env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'LOCALHOST'


def test_tests_sharing_a_module_fixture_get_one_xdist_group(monkeypatch):
    import conftest

    class Item:
        def __init__(self, module, fixtures, marked=False):
            self.path = type('P', (), {'name': module})()
            self.fixtures, self.marked = fixtures, marked

        def get_closest_marker(self, name):
            return object() if self.marked and name == 'xdist_group' else None
    items = [Item('a.py', ['x']), Item('a.py', ['x', 'y']), Item('a.py', ['y']),
             Item('a.py', ['z']), Item('b.py', ['x']), Item('a.py', []),
             Item('a.py', ['x'], marked=True)]
    monkeypatch.setattr(conftest, '_module_fixtures', lambda item: sorted(item.fixtures))
    got = conftest._shared_fixture_groups(items)
    assert [got.get(i) for i in items] == ['a.py::x', 'a.py::x', 'a.py::x', 'a.py::z',
                                           'b.py::x', None, None]


@pytest.mark.parametrize('frame_id', ['', 'w', 'odom', 'a_longer_frame_name'])
def test_the_probes_state_decoder_reads_what_rclpy_serialises(frame_id):
    """helpers.ros.state_fields (the SafetyProbe's raw /walker/state) against rclpy's own
    serialisation, for frame_ids that move the fields' alignment."""
    from rclpy.serialization import serialize_message
    from cpg_msgs.msg import WalkerState
    from helpers.ros import state_fields
    for closed in (False, True):
        m = WalkerState(step=2 ** 40 + 7, omega_right=-1.25, omega_left=3.5,
                        moment_right=0.0625, moment_left=-7.75, loop_closed=closed,
                        stance_right=True, stance_left=not closed, theta_left=9.0,
                        energy_right=11.0, kinetic_energy=13.0)
        m.header.frame_id = frame_id
        assert state_fields(serialize_message(m)) == (2 ** 40 + 7, -1.25, 3.5, 0.0625,
                                                      -7.75, closed)


def test_waiting_for_strides_of_a_run_that_ended_fails_at_once_with_its_reason(domain):
    """Probe.wait_strides(..., run=run) does not wait out its timeout for a graph that is
    gone: it fails with the run's exit code and the end of its stderr."""
    import types
    from helpers.ros import Probe
    proc = subprocess.Popen([sys.executable, '-c', 'import sys; sys.stderr.write('
                             '"cpgwalk: error: the graph did not connect\\n"); sys.exit(4)'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    proc.wait(timeout=60)
    probe = Probe(domain)
    try:
        with pytest.raises(AssertionError, match=r'the run ended \(exit 4\) after 0 of 2 '
                                                 r'strides: cpgwalk: error: the graph did'):
            probe.wait_strides(2, timeout=600, run=types.SimpleNamespace(proc=proc))
    finally:
        probe.close()
