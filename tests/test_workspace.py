"""Smoke tests of the workspace itself: the built overlay, the ROS client library, DDS.

These fail first when scripts/setup or scripts/env.sh is broken, so a red run here means
'fix the environment', not 'fix the physics'.
"""

import os
import pathlib

import pytest

REPO = pathlib.Path(__file__).resolve().parent.parent
INSTALL = REPO / 'install'

# Console scripts declared in the setup.py files: what `ros2 run <pkg> <exe>` runs.
CONSOLE_SCRIPTS = {
    'cpg_controller': ['cpg'],
    'walker_sim': ['walker_sim', 'monitor'],
}


def test_cpg_msgs_import_from_the_message_packages_install_of_these_sources():
    """cpg_msgs comes from the install scripts/setup built for this clone's message
    sources (in the user's cache, named in build/.cpgwalk-msgs-prefix), a copy of them."""
    from cpg_msgs import msg

    prefix = pathlib.Path((REPO / 'build' / '.cpgwalk-msgs-prefix').read_text().strip())
    assert os.environ.get('CPGWALK_MSGS_PREFIX') == str(prefix)
    module_file = pathlib.Path(msg.__file__).resolve()
    assert (prefix / 'install' / 'cpg_msgs').resolve() in module_file.parents, module_file
    assert (prefix / 'complete').exists()
    for path in (REPO / 'cpg_msgs' / 'msg').glob('*.msg'):
        assert (prefix / 'src' / 'cpg_msgs' / 'msg' / path.name).read_bytes() == \
            path.read_bytes(), path.name


def test_cpg_msgs_round_trip_through_cdr_and_document_their_units():
    """Each message serialises and deserialises to the same values (the types the fields
    were generated with hold them), and its definition file gives every field a unit."""
    from builtin_interfaces.msg import Time
    from cpg_msgs.msg import CpgState, GaitMetrics, HipEffortCommand, WalkerState
    from rclpy.serialization import deserialize_message, serialize_message

    msgs = [WalkerState(step=7, x_hip=0.25, theta_right=0.1, stance_left=True),
            HipEffortCommand(joint_name='left_hip', step=57, effort=-1.5,
                             feedback_stamp=Time(sec=0, nanosec=7_000_000), feedback_step=7),
            CpgState(leg='right', u_flexor=0.3, phi=0.01),
            GaitMetrics(stride_index=3, stride_length=0.5, stride_period=1.25,
                        deadline_misses=0, converged=True)]
    for m in msgs:
        back = deserialize_message(serialize_message(m), type(m))
        assert back == m, type(m).__name__
    # every field is described in the file's opening comment (with its unit there)
    import re
    for path in (REPO / 'cpg_msgs' / 'msg').glob('*.msg'):
        text = path.read_text()
        comment = '\n'.join(ln for ln in text.splitlines() if ln.startswith('#'))
        fields = [ln.split()[1] for ln in text.splitlines()
                  if ln.strip() and not ln.startswith('#') and len(ln.split()) >= 2]
        assert fields and '[' in comment, path.name
        for name in fields:
            stem = re.sub(r'_(right|left|p50|p99)$', '', re.sub(r'_(right|left)$', '', name))
            assert stem in comment, (path.name, name)


def test_rclpy_context_on_a_private_domain(monkeypatch, domain):
    # A domain of its own, on this host only: parallel runs and other graphs stay apart.
    # rclpy takes it from ROS_DOMAIN_ID here (the ``ros`` fixture passes it explicitly).
    domain_id = domain
    monkeypatch.setenv('ROS_DOMAIN_ID', str(domain_id))
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

    import rclpy
    from cpg_msgs.msg import WalkerState

    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        assert context.ok()
        assert context.get_domain_id() == domain_id
        node = rclpy.create_node('workspace_smoke', context=context)
        try:
            # Loads the generated type support of cpg_msgs through the rmw.
            publisher = node.create_publisher(WalkerState, 'smoke/walker_state', 1)
            publisher.publish(WalkerState(step=1))
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    assert not context.ok()


@pytest.mark.parametrize('package', sorted(CONSOLE_SCRIPTS))
def test_console_scripts_install_where_ros2_run_looks(package):
    lib_dir = INSTALL / package / 'lib' / package
    assert lib_dir.is_dir(), lib_dir
    for exe in CONSOLE_SCRIPTS[package]:
        path = lib_dir / exe
        assert path.is_file() and os.access(path, os.X_OK), path


def test_parameter_files_install_where_ros2_run_finds_them():
    """config/ is installed into share/walker_sim/config, the place a user points
    `ros2 run ... --params-file` at from any directory."""
    share = INSTALL / 'walker_sim' / 'share' / 'walker_sim' / 'config'
    for src in (REPO / 'config').glob('*.yaml'):
        assert (share / src.name).read_text() == src.read_text(), src.name


def test_the_kernel_cache_is_filled_once_per_kernel_source(tmp_path, monkeypatch):
    """scripts/setup fills numba's cache folder of the current kernel sources once (a
    marker file says so); a second setup finds the marker and compiles nothing."""
    from walker_sim.loop import kernel_cache
    calls = []
    monkeypatch.setattr(kernel_cache, 'fill', lambda: calls.append(1))
    monkeypatch.setenv('NUMBA_CACHE_DIR', str(tmp_path / 'key'))
    assert kernel_cache.main([]) == 0 and calls == [1]
    assert (tmp_path / 'key' / kernel_cache.MARKER).read_text().endswith('s of CPU\n')
    assert kernel_cache.main([]) == 0 and calls == [1]
    # scripts/test runs scripts/setup first: the suite's own folder (scripts/env.sh) is filled
    monkeypatch.undo()
    assert os.path.exists(os.path.join(os.environ['NUMBA_CACHE_DIR'], kernel_cache.MARKER))


def test_a_kernel_compiled_in_one_clone_is_loaded_in_another_and_a_changed_one_is_not(
        tmp_path):
    """numba's cache is shared by the clones of the same sources (scripts/env.sh points
    NUMBA_CACHE_DIR at the user's cache, cpgwalk_common.numba_cache files kernels by
    their path inside the workspace): the same module in a second clone at another path
    loads the first one's machine code; an edited one compiles, not the stale code."""
    import subprocess
    import sys
    src = ('from numba import njit\n'
           '@njit(cache=True)\n'
           'def twice(x):\n'
           '    return %s\n')
    probe = ('import sys; sys.path.insert(0, sys.argv[1]); import kmod\n'
             'r = kmod.twice(21.0)\n'
             'print(r, sum(kmod.twice.stats.cache_hits.values()))\n')
    cache = tmp_path / 'numba'

    def run(clone, body):
        (clone / 'pkg').mkdir(parents=True, exist_ok=True)
        (clone / 'pkg' / 'kmod.py').write_text(src % body)
        env = dict(os.environ, CPGWALK_ROOT=str(clone), NUMBA_CACHE_DIR=str(cache))
        assert env['NUMBA_CACHE_LOCATOR_CLASSES'].startswith(
            'cpgwalk_common.numba_cache.WorkspaceCacheLocator,')
        out = subprocess.run([sys.executable, '-c', probe, str(clone / 'pkg')], env=env,
                             capture_output=True, text=True, timeout=120)
        assert out.returncode == 0, out.stderr
        value, hits = out.stdout.split()
        return float(value), int(hits)
    assert run(tmp_path / 'a', '2.0 * x') == (42.0, 0)      # compiled, written
    assert run(tmp_path / 'b', '2.0 * x') == (42.0, 1)      # another clone: loaded
    assert run(tmp_path / 'c', '3.0 * x') == (63.0, 0)      # edited: compiled, not stale
    assert [p.name for p in cache.iterdir()] == ['ws_pkg']   # one folder for all clones
