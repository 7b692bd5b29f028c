"""The stick figure's frame on /tf_static, and `cpgwalk run --foxglove`: a real Foxglove
WebSocket client (the protocol's own library, @foxglove/ws-protocol from npm, with the
ros2msg parser and CDR reader Foxglove uses) subscribes and decodes the graph's messages."""

import json
import math
import os
import shutil
import socket
import subprocess
from pathlib import Path

import pytest

from helpers import Ros, Run, leased_domain, node_pids, node_processes
from helpers.graph import graph_slot, wait_no_new_nodes

HERE = Path(__file__).resolve().parent
#: the npm packages of the client, exact versions
NPM_PACKAGES = ('@foxglove/ws-protocol@0.8.0', '@foxglove/rosmsg@5.0.5',
                '@foxglove/rosmsg2-serialization@3.1.0')


def test_ground_transform_places_the_markers_frame_by_the_slope():
    from walker_sim.nodes.markers import GROUND_FRAME, WORLD_FRAME, ground_transform
    slope = 0.05
    tf = ground_transform(123, slope).transforms[0]
    assert (tf.header.frame_id, tf.child_frame_id) == (WORLD_FRAME, GROUND_FRAME)
    q = tf.transform.rotation
    assert math.isclose(q.x ** 2 + q.y ** 2 + q.z ** 2 + q.w ** 2, 1.0)
    # the rotation of a point 1 m downhill along the ground: (cos a, 0, -sin a) in world
    x, y, z, w = q.x, q.y, q.z, q.w
    rx = 1 - 2 * (y * y + z * z)
    rz = 2 * (x * z - w * y)
    assert math.isclose(rx, math.cos(slope)) and math.isclose(rz, -math.sin(slope))


def _free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


@pytest.fixture(scope='module')
def bridged_run():
    """One lockstep run with the Foxglove bridge, read by the tests below (nothing they do
    changes it): (run, its domain, the bridge's port, {node: pid}). No node of it may
    outlive it (as no_leftover_nodes checks for a test's own run)."""
    before = set(node_processes())
    port = _free_port()
    with leased_domain() as domain, graph_slot(exclusive=False):
        # (120 s simulated: about 240 stride lines, which the pipe holds unread)
        run = Run(domain, '--foxglove', str(port), '--duration', '120',
                  '--set', 'walker_sim.warmup=1.0')
        try:
            pids = node_pids(run)
            yield run, domain, port, pids
        finally:
            run.kill()
    wait_no_new_nodes(before)


@pytest.mark.graph
def test_tf_static_is_latched_with_world_to_ground_and_the_markers_use_ground(bridged_run):
    """A subscriber that joins after the walker published gets /tf_static (transient local,
    as tf2's static broadcaster): world -> ground; the markers are in 'ground'."""
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from tf2_msgs.msg import TFMessage
    from visualization_msgs.msg import MarkerArray
    _, domain, _, _ = bridged_run
    ros = Ros(domain, name='tf_probe')
    got = {'tf': [], 'markers': []}
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    ros.probe.create_subscription(TFMessage, '/tf_static', got['tf'].append, latched)
    ros.probe.create_subscription(MarkerArray, '/walker/markers', got['markers'].append, 10)
    try:
        ros.spin_until(lambda: got['tf'] and got['markers'], timeout=60)
    except AssertionError:
        pass                    # (what did not come is told below)
    finally:
        ros.close()
    assert got['tf'], 'no /tf_static received'
    frames = [(t.header.frame_id, t.child_frame_id) for t in got['tf'][-1].transforms]
    assert frames == [('world', 'ground')]
    assert {m.header.frame_id for m in got['markers'][0].markers} == {'ground'}


@pytest.fixture(scope='module')
def foxglove_client(tmp_path_factory):
    """The client script with its npm packages, installed once into a cache folder;
    skipped, saying why, when node or npm is missing or the registry cannot be reached."""
    node, npm = shutil.which('node'), shutil.which('npm')
    if not node or not npm:
        pytest.skip('node and npm are needed for the Foxglove client test')
    cache = Path(os.environ.get('XDG_CACHE_HOME', Path.home() / '.cache')) / 'cpgwalk' / (
        'npm-foxglove-' + '-'.join(p.rsplit('@', 1)[1] for p in NPM_PACKAGES))
    if not (cache / 'node_modules' / '@foxglove' / 'rosmsg2-serialization').is_dir():
        cache.mkdir(parents=True, exist_ok=True)
        try:
            r = subprocess.run([npm, 'install', '--no-audit', '--no-fund', '--prefix',
                                str(cache), *NPM_PACKAGES], capture_output=True, text=True,
                               timeout=240)
        except subprocess.TimeoutExpired:
            pytest.skip('npm install of %s timed out (registry unreachable?)'
                        % ' '.join(NPM_PACKAGES))
        if r.returncode != 0:
            pytest.skip('npm install of %s failed (registry unreachable?): %s'
                        % (' '.join(NPM_PACKAGES), r.stderr.strip()[-300:]))
    script = cache / 'foxglove_client.mjs'
    shutil.copyfile(HERE / 'js' / 'foxglove_client.mjs', script)
    return node, script


@pytest.mark.graph
@pytest.mark.slow
def test_foxglove_client_receives_and_decodes_the_graph(foxglove_client, bridged_run):
    node, script = foxglove_client
    run, _, port, pids = bridged_run
    topics = ['/walker/markers', '/tf_static', '/joint_states', '/cpg_left/command',
              '/gait/metrics', '/diagnostics']
    assert 'foxglove_bridge' in pids
    # connect late, as a user opening Foxglove on a running graph: the bridge got the
    # one /tf_static message long before, and must send it again to this client
    run.read_until('stride   1 ')
    r = subprocess.run([node, '--experimental-websocket', str(script),
                        'ws://127.0.0.1:%d' % port, '90', *topics],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, (r.stdout[-2000:], r.stderr[-2000:])
    out = json.loads(r.stdout)
    got = out['topics']
    assert set(topics) <= set(got), (sorted(got), out['channels'])
    for t in topics:
        assert got[t]['encoding'] == 'cdr' and got[t]['count'] >= 1
    assert got['/joint_states']['schema'] == 'sensor_msgs/msg/JointState'
    js = got['/joint_states']['messages'][0]
    assert sorted(js['name']) == ['left_hip', 'right_hip'] and len(js['position']) == 2
    assert all(math.isfinite(v) for v in js['position'] + js['velocity'] + js['effort'])
    tf = got['/tf_static']['messages'][0]['transforms'][0]
    assert got['/tf_static']['schema'] == 'tf2_msgs/msg/TFMessage'
    assert (tf['header']['frame_id'], tf['child_frame_id']) == ('world', 'ground')
    markers = got['/walker/markers']['messages'][0]['markers']
    assert {m['header']['frame_id'] for m in markers} == {'ground'} and len(markers) == 6
    cmd = got['/cpg_left/command']['messages'][0]
    assert cmd['joint_name'] == 'left_hip' and math.isfinite(cmd['effort'])
    gm = got['/gait/metrics']['messages'][0]
    assert gm['stride_period'] > 0 and 0 < gm['efficiency'] <= 100
    assert got['/diagnostics']['messages'][0]['status']
