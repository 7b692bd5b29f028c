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

In parallel (scripts/test: pytest-xdist, --dist loadgroup):

- a module-scoped fixture would be computed once in every worker that runs one of its
  tests: the tests that use one are put into one xdist group (``module.py::fixture``),
  so it is computed once;
- the tests marked ``realtime`` go into the xdist group ``realtime`` (one after another,
  in one worker), and each holds the host's graph slot alone while the other ``graph``
  tests share it (helpers.graph.graph_slot): a realtime run's deadlines never compete
  with another graph run of these tests.

A test with an xdist_group mark of its own keeps that.
"""

import json
import os

import pytest

from helpers import commands, cpu_log
from helpers.domains import lease_domain
from helpers.graph import graph_slot, mark_owner, node_processes, wait_no_new_nodes
from helpers.ros import Ros


def pytest_configure(config):
    # the processes this pytest process starts carry its PID (no_leftover_nodes, and the
    # graph tests that look for their own nodes, tell them apart from another worker's)
    mark_owner()
    config.pluginmanager.register(_GroupsReachXdist(), 'cpgwalk-groups-reach-xdist')
    cpu_log.register(config)            # CPGWALK_TEST_CPU_LOG=DIR: each test's CPU


class _GroupsReachXdist:
    """In an xdist worker under --dist loadgroup, after xdist's own hook: every test with
    an xdist_group mark must carry its group in its node id (``...@group``), which is how
    xdist's scheduler learns it. With pytest 9.2 and pytest-xdist 3.8 it did not
    (pytest-dev/pytest-xdist#1386: pytest's node ids became structured and xdist's suffix
    no longer lands), so no group was kept: module fixtures were computed in both
    workers and realtime tests ran beside the rest. requirements.txt pins a pytest that
    works; this check fails the run should a pin move."""

    @pytest.hookimpl(trylast=True)
    def pytest_collection_modifyitems(self, config, items):
        if not (os.environ.get('PYTEST_XDIST_WORKER') and config.getvalue('loadgroup')):
            return
        # (xdist's own reading: a group suffix is an '@' after the last ']')
        lost = [it.nodeid for it in items
                if _group(it) is not None and it.nodeid.rfind('@') <= it.nodeid.rfind(']')]
        if lost:        # (an error raised here reaches the user as an INTERNALERROR
            # without its text: every test fails with it instead)
            self.lost = ('pytest-xdist does not see the xdist_group of %d tests (e.g. %s): '
                         'this pytest and pytest-xdist do not work together (pytest-dev/'
                         'pytest-xdist#1386); use the versions requirements.txt pins'
                         % (len(lost), lost[0]))

    lost = ''

    def pytest_runtest_setup(self, item):
        if self.lost:
            pytest.fail(self.lost, pytrace=False)


def _module_fixtures(item):
    """Names of the module-scoped fixtures ``item`` uses (directly or through another
    fixture), sorted."""
    info = getattr(item, '_fixtureinfo', None)
    if info is None:
        return []
    names = []
    for name in item.fixturenames:
        defs = info.name2fixturedefs.get(name)
        if defs and defs[-1].scope == 'module':
            names.append(name)
    return sorted(names)


#: xdist groups measured to take minutes: started first, so they do not end the run late
START_FIRST = ('test_figures.py::quick_cl',)


@pytest.hookimpl(tryfirst=True)
def pytest_collection_modifyitems(config, items):
    # (before xdist's own hook, which turns the marks into the groups it schedules)
    for item in items:
        if item.get_closest_marker('realtime') and not item.get_closest_marker('xdist_group'):
            item.add_marker(pytest.mark.xdist_group('realtime'))
        if item.get_closest_marker('realtime') and not item.get_closest_marker('flaky'):
            # its deadlines are the host's: a failure on a loaded shared host is run once
            # more (pytest-rerunfailures), and the report says it was rerun
            item.add_marker(pytest.mark.flaky(reruns=1))
    for item, group in _shared_fixture_groups(items).items():
        item.add_marker(pytest.mark.xdist_group(group))
    if os.environ.get('PYTEST_XDIST_WORKER'):
        # a worker's collection order is the order xdist hands out the work (scripts/test
        # turns its own reordering off): the long units first, each group kept together
        items[:] = _long_first(items)


def _group(item):
    mark = item.get_closest_marker('xdist_group')
    return mark.args[0] if mark is not None and mark.args else None


def _rank(item):
    """0: a group of START_FIRST, 1: the realtime group (while START_FIRST's niced figure
    runs leave it the CPU), 2: slow, 3: the rest, and after them 4, 5: the same for the
    other graph tests. While one worker runs the realtime group, which holds the graph
    slot alone, the other takes the tests that need no slot; a graph test there would
    wait for the slot, its worker idle, until the realtime group ends."""
    group = _group(item)
    if group in START_FIRST:
        return 0
    if group == 'realtime':
        return 1
    graph = 2 if item.get_closest_marker('graph') else 0
    return graph + (2 if item.get_closest_marker('slow') else 3)


def _long_first(items):
    """``items`` by the rank of their xdist group (or their own), groups kept together,
    the collection order kept within a rank."""
    unit = [_group(it) or it.nodeid for it in items]
    rank, first = {}, {}
    for i, (it, u) in enumerate(zip(items, unit)):
        rank[u] = min(rank.get(u, 9), _rank(it))
        first.setdefault(u, i)
    order = sorted(range(len(items)), key=lambda i: (rank[unit[i]], first[unit[i]], i))
    return [items[i] for i in order]


def _shared_fixture_groups(items):
    """{item: group name} for the items without an xdist group that use a module-scoped
    fixture. Fixtures one test uses together are one group (union-find over (module,
    fixture)), named after the first of them in sorted order."""
    parent = {}

    def find(k):
        while parent.setdefault(k, k) != k:
            k = parent[k]
        return k
    uses = {}
    for item in items:
        keys = [(item.path.name, name) for name in _module_fixtures(item)]
        if keys and not item.get_closest_marker('xdist_group'):
            uses[item] = keys
            root = find(keys[0])
            for k in keys[1:]:
                parent[find(k)] = root
    members = {}
    for k in list(parent):
        members.setdefault(find(k), []).append(k)
    return {item: '%s::%s' % min(members[find(keys[0])]) for item, keys in uses.items()}


@pytest.fixture(autouse=True)
def _graph_slot(request):
    """A ``graph`` test holds the host's graph slot: shared, or alone if ``realtime``."""
    if request.node.get_closest_marker('graph') is None:
        yield
        return
    with graph_slot(exclusive=request.node.get_closest_marker('realtime') is not None):
        yield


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
