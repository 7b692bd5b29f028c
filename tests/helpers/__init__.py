"""What tests share, importable as ``helpers`` (pytest.ini puts tests/ on the path):

==================  ===================================================================
helpers.paths       ROOT, CPGWALK, installed(package, executable)
helpers.domains     lease_domain(), leased_domain(), env_for(domain): ROS domains no two
                    tests on this host share (the ``domain`` fixture uses these)
helpers.ros         Ros (a Context, executor and probe node: the ``ros`` fixture), Probe
                    and SafetyProbe (a test-side node on a running graph)
helpers.graph       Run (`cpgwalk run` as a child), node_pids, pid_of, node_processes,
                    graph_slot (realtime runs alone)
helpers.commands    run_cpgwalk (the ``cpgwalk`` fixture), cli (in-process, with capsys)
helpers.offline     passive_walk (a Radau run several modules compare with)
==================  ===================================================================

The names are also here, so ``from helpers import Run, Probe, env_for`` works. A new
shared helper goes into the module of its kind (or a new one) and into the imports
below; fixtures (``domain``, ``ros``, ``cpgwalk``, ...) are in tests/conftest.py. A test
that talks ROS takes the ``domain`` fixture (or ``leased_domain()`` in a fixture of a
wider scope) and never picks a domain id itself.
"""

from .commands import cli, run_cpgwalk
from .domains import env_for, lease_domain, leased_domain
from .graph import Run, node_pids, node_processes, pid_of
from .offline import passive_walk
from .paths import CPGWALK, ROOT, installed
from .ros import Probe, Ros, SafetyProbe

__all__ = ['CPGWALK', 'ROOT', 'Probe', 'Ros', 'Run', 'SafetyProbe', 'cli', 'env_for',
           'installed', 'lease_domain', 'leased_domain', 'node_pids', 'node_processes',
           'passive_walk', 'pid_of', 'run_cpgwalk']
