"""The suite's fixtures. The helpers they use, and that tests import (``from helpers
import Run, Probe, ...``), are in tests/helpers/; the markers and the python path in
pytest.ini at the repository top.

Fixtures:

- ``domain``: a ROS domain of this test's own (leased host-wide, see helpers.domains).
- ``ros``: an rclpy Context on that domain with an executor and a probe node, shut down
  after the test: every in-process node test uses it (helpers.ros.Ros).
- ``cpgwalk``: scripts/cpgwalk as a child process.
- ``no_leftover_nodes``: fails a test whose node processes outlive it.
- ``offline_closed_loop``: `cpgwalk closed-loop --json` results, each computed once per
  worker (several graph tests compare with the same offline run).
"""

import json

import pytest

from helpers import commands
from helpers.domains import lease_domain
from helpers.graph import mark_owner, node_processes, wait_no_new_nodes
from helpers.ros import Ros


def pytest_configure(config):
    # the processes this pytest process starts carry its PID (no_leftover_nodes, and the
    # graph tests that look for their own nodes, tell them apart from another worker's)
    mark_owner()


@pytest.fixture
def domain():
    """A ROS domain id no other test on this host uses until this one ends."""
    lease = lease_domain()
    yield lease.domain
    lease.release()


@pytest.fixture
def ros(monkeypatch, domain):
    """An rclpy Context initialised on ``domain`` (discovery on this host only), an
    executor and a probe node; the node under test is made in ``ros.ctx`` and added with
    ``ros.add(node)``. Shut down after the test."""
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain))
    r = Ros(domain)
    yield r
    r.close()


@pytest.fixture
def cpgwalk():
    """Run scripts/cpgwalk with arguments; returns the CompletedProcess (text)."""
    return commands.run_cpgwalk


@pytest.fixture
def no_leftover_nodes():
    """Fails the test if a node process it started outlives it (by 10 s)."""
    before = set(node_processes())
    yield
    wait_no_new_nodes(before)


@pytest.fixture(scope='session')
def offline_closed_loop():
    """``offline_closed_loop(*args)``: the parsed --json output of `cpgwalk closed-loop
    ARGS --json` (it must succeed), computed once per argument list."""
    done = {}

    def get(*args):
        if args not in done:
            r = commands.run_cpgwalk('closed-loop', *args, '--json')
            assert r.returncode == 0, r.stderr
            done[args] = json.loads(r.stdout)
        return done[args]
    return get
