"""The safety supervisor's core (pure): refusals, watchdog, latches, limits, fall check."""

import math

import pytest

from walker_sim.core.safety import (SafetyParams, SafetySupervisor, soft_effort_bounds,
                                    stance_slip)

H_NS = 1_000_000


def sup(**kw):
    return SafetySupervisor(SafetyParams(**kw), 1e-3, 1.0, -1.0)


def check(s, leg='right', step=60, effort=0.01, stamp=None, fb=10, from_sample=True,
          last=20, queued=False):
    return s.check_command(leg, step, effort, step * H_NS if stamp is None else stamp, H_NS,
                           fb, from_sample, last, queued)


def test_params_have_units_ranges_and_refuse_bad_values():
    p = SafetyParams()
    assert p.on_timeout == 'zero' and p.cmd_timeout > 0
    for bad in ({'cmd_timeout': 0.0}, {'max_effort': math.nan}, {'on_timeout': 'brake'},
                {'max_effort_rate': -1.0}, {'soft_theta_min': 0.5, 'soft_theta_max': 0.4},
                {'fall_leg_angle': math.inf}):
        with pytest.raises(ValueError):
            SafetyParams(**bad)


def test_refusals_are_counted_by_reason_and_the_pipeline_depth_is_learnt():
    s = sup()
    assert check(s, step=2, fb=0, from_sample=False) is None      # history, before start
    assert check(s, step=60, fb=10) is None                       # N = 50 learnt
    assert s.lookahead == 50
    assert check(s, effort=math.nan) == 'non_finite'
    assert check(s, effort=math.inf) == 'non_finite'
    assert check(s, effort=1e6) == 'out_of_range'
    assert check(s, stamp=61 * H_NS) == 'wrong_stamp'             # stamp is not its step's
    assert check(s, step=75, fb=25, last=20) == 'wrong_stamp'     # a sample not yet sent
    assert check(s, step=70, fb=10) == 'wrong_stamp'              # lead is not N
    assert check(s, step=3, fb=0, from_sample=False) == 'wrong_stamp'  # history, too late
    assert check(s, queued=True) == 'duplicate'
    c = s.counts()
    assert (c['refused_non_finite_right'], c['refused_out_of_range_right'],
            c['refused_wrong_stamp_right'], c['refused_duplicate_right']) == (2, 1, 4, 1)
    assert c['refused'] == 8 and c['refused_non_finite_left'] == 0


def test_watchdog_trips_after_cmd_timeout_and_releases_on_a_fresh_command():
    s = sup(cmd_timeout=0.01)
    assert s.watchdog('right', False, 0.0) is None                # not armed: nothing
    s.arm(1.0)
    assert s.watchdog('right', False, 1.005) is None
    ev = s.watchdog('right', False, 1.0101)
    assert ev.kind == 'tripped' and ev.leg == 'right'
    assert s.watchdog('right', False, 1.02) is None               # one event per trip
    assert s.limit('right', 0.03, 0.0, 0.0) == 0.0                # zero: the passive walker
    assert s.limit('left', 0.03, 0.0, 0.0) == 0.03                # the other hip goes on
    assert s.watchdog('right', True, 1.03).kind == 'accepted_again'
    assert s.limit('right', 0.03, 0.0, 0.0) == 0.03
    assert s.counts()['trips_right'] == 1


def test_on_timeout_hold_keeps_the_last_applied_moment():
    s = sup(cmd_timeout=0.01, on_timeout='hold')
    s.arm(0.0)
    assert s.limit('left', 0.02, 0.0, 0.0) == 0.02
    s.watchdog('left', False, 0.02)
    assert s.limit('left', 0.5, 0.0, 0.0) == 0.02


def test_effort_clamp_and_rate_limit_count_only_when_they_act():
    s = sup(max_effort=1.0, max_effort_rate=100.0)              # 0.1 N m per period
    m = 0.0
    for _ in range(5):
        m = s.limit('right', 0.05, 0.0, 0.0)
    assert m == 0.05 and s.counts()['clamped'] == 0               # untouched, bit for bit
    assert s.limit('right', 0.5, 0.0, 0.0) == pytest.approx(0.15)
    assert s.hips['right'].clamps['rate'] == 1
    for _ in range(20):
        m = s.limit('right', 3.0, 0.0, 0.0)
    assert m == 1.0 and s.hips['right'].clamps['effort'] == 20
    assert s.limit('right', -1.0, 0.0, 0.0) == pytest.approx(0.9)


def test_soft_limit_law_is_inactive_inside_and_pushes_back_outside():
    p = SafetyParams()
    for th, om in ((0.0, 0.0), (0.3, 3.5), (-0.3, -8.0), (0.5, 10.0)):
        assert soft_effort_bounds(th, om, p) == (-p.max_effort, p.max_effort)
    lo, hi = soft_effort_bounds(1.05, 0.0, p)                     # beyond the upper limit
    assert hi < 0.0 and lo == -p.max_effort                      # only pushing back allowed
    lo, hi = soft_effort_bounds(-1.05, 0.0, p)
    assert lo > 0.0 and hi == p.max_effort
    # at the limit, moving outwards: the bound brakes in proportion to the speed
    lo, hi = soft_effort_bounds(1.0, 0.2, p)
    assert hi == pytest.approx(-p.soft_k_velocity * 0.2)
    s = sup()
    # tau = -M: a positive M drives theta negative; at theta beyond -1 only M < 0 passes
    assert s.limit('right', 0.04, -1.05, 0.0) < 0.0
    assert s.hips['right'].clamps['soft_limit'] == 1


def test_emergency_stop_latches_and_reset_needs_a_safe_state():
    s = sup(cmd_timeout=0.01)
    s.arm(0.0)
    s.emergency_stop(0.0)
    assert s.limit('right', 0.03, 0.0, 0.0) == 0.0 and s.limit('left', 0.03, 0.0, 0.0) == 0.0
    ok, why, _ = s.reset(0.0, 0.5, 0.0, 0.0)                      # hip sunk: not safe
    assert not ok and 'hip sank' in why and s.estopped
    s.watchdog('left', False, 0.1)                                # left trips
    ok, why, _ = s.reset(0.1, 1.0, 0.0, 0.0)
    assert not ok and 'left' in why
    s.watchdog('left', True, 0.11)
    ok, why, ev = s.reset(0.11, 1.0, 0.0, 0.0)
    assert ok and ev.kind == 'reset' and not s.estopped
    assert s.limit('right', 0.03, 0.0, 0.0) == 0.03


def test_fall_check_latches_for_good():
    s = sup()
    assert s.fall_check(0.0, 0.99, 0.2, -0.2, 0.001) is None
    ev = s.fall_check(0.0, 0.8, 0.2, -0.2, 0.0)
    assert ev.kind == 'fall' and 'hip sank' in ev.text
    assert s.fall_check(0.0, 0.8, 0.2, -0.2, 0.0) is None        # once
    assert s.limit('left', 0.02, 0.0, 0.0) == 0.0
    ok, why, _ = s.reset(0.0, 1.0, 0.0, 0.0)
    assert not ok and 'fall' in why
    assert 'leg angle' in sup().fall_check(0, 1.0, 1.3, 0.0, 0.0).text
    assert 'slides' in sup().fall_check(0, 1.0, 0.0, 0.0, 0.9).text
    assert stance_slip(1.0, 0.0, -1.0, 1.0) == 0.0                # rolling over the foot


def test_a_publisher_whose_node_is_not_known_yet_is_refused_until_its_name_comes():
    """The graph can know a command topic's publisher before the name of its node (rmw
    learns the node names apart from the endpoints): its commands are refused while the
    name is unknown, and trusted from the first message after the name is known, although
    the publisher count never changed (once the verdict was kept until the count changed:
    a lockstep walker then waited 5 s per period for ever). A second publisher is refused
    as before, and reported once, not at every message."""
    import types
    from rclpy.clock import Clock
    from walker_sim.nodes.safety_guard import UNKNOWN_NODE, SafetyGuard

    def info(name):
        return types.SimpleNamespace(node_name=name, node_namespace='/')
    graph = {'/cpg_left/command': [info(UNKNOWN_NODE)]}
    published, logged = [], []
    node = types.SimpleNamespace(
        h=1e-3, walker=types.SimpleNamespace(k=0), get_clock=Clock,
        create_service=lambda *a: None,
        get_publishers_info_by_topic=lambda topic: graph[topic],
        get_logger=lambda: types.SimpleNamespace(info=logged.append),
        pub_diag=types.SimpleNamespace(publish=published.append))
    sub = types.SimpleNamespace(topic_name='/cpg_left/command',
                                get_publisher_count=lambda: len(graph['/cpg_left/command']))
    guard = SafetyGuard(node, ['left'], [sub], 1.0, -1.0, SafetyParams())
    assert not guard._publisher_trusted('left') and not guard._publisher_trusted('left')
    assert len(published) == 1 and UNKNOWN_NODE in guard._why['left']
    graph['/cpg_left/command'] = [info('cpg_left')]          # the name comes; count 1
    assert guard._publisher_trusted('left') and logged and 'trusted' in logged[-1]
    graph['/cpg_left/command'] = [info('cpg_left'), info('probe')]
    assert not guard._publisher_trusted('left') and not guard._publisher_trusted('left')
    assert len(published) == 2 and 'has 2 publishers' in guard._why['left']


def test_the_loop_waits_until_every_command_topic_has_its_one_known_publisher():
    """publishers_ready (walker_sim's wait for the graph): a reason while a topic has no
    publisher, one whose node name is not known yet, another node, or two; '' once each
    has exactly its own. Waiting reports nothing on /diagnostics (a CI run refused a
    lockstep run's first two arrays when the loop started before cpg_left's name came)."""
    import types
    from rclpy.clock import Clock
    from walker_sim.nodes.safety_guard import UNKNOWN_NODE, SafetyGuard

    def info(name):
        return types.SimpleNamespace(node_name=name, node_namespace='/')
    graph = {'/cpg_left/command': [], '/cpg_right/command': [info('cpg_right')]}
    published = []
    node = types.SimpleNamespace(
        h=1e-3, walker=types.SimpleNamespace(k=0), get_clock=Clock,
        create_service=lambda *a: None,
        get_publishers_info_by_topic=lambda topic: graph[topic],
        get_logger=lambda: types.SimpleNamespace(info=print),
        pub_diag=types.SimpleNamespace(publish=published.append))
    subs = [types.SimpleNamespace(topic_name='/cpg_%s/command' % leg,
                                  get_publisher_count=lambda leg=leg: len(
                                      graph['/cpg_%s/command' % leg]))
            for leg in ('left', 'right')]
    guard = SafetyGuard(node, ['left', 'right'], subs, 1.0, -1.0, SafetyParams())
    for left, shown in (([], '-'), ([info(UNKNOWN_NODE)], UNKNOWN_NODE),
                        ([info('probe')], 'probe'), ([info('cpg_left'), info('x')], 'x')):
        graph['/cpg_left/command'] = left
        why = guard.publishers_ready()
        assert why.startswith('/cpg_left/command:') and shown in why, why
        assert 'the node cpg_left' in why
    graph['/cpg_left/command'] = [info('cpg_left')]
    assert guard.publishers_ready() == ''
    graph['/cpg_right/command'] = [info(UNKNOWN_NODE)]
    assert guard.publishers_ready().startswith('/cpg_right/command:')
    assert published == []


def test_commands_that_come_before_their_publishers_name_are_held_then_judged():
    """The CPG sends its defined history once, when it sees the walker's subscription; the
    walker may not know the publisher's node name yet. Those commands are held (not
    refused: a lockstep walker once waited 5 s a period for ever for the history it had
    refused), handed back in order once every name is known, and judged then: the node
    allowed is admitted, another node refused."""
    import types
    from rclpy.clock import Clock
    from walker_sim.nodes.safety_guard import UNKNOWN_NODE, SafetyGuard

    def info(name):
        return types.SimpleNamespace(node_name=name, node_namespace='/')

    def stamp(ns):
        return types.SimpleNamespace(ns=ns)

    def command(step):
        return types.SimpleNamespace(step=step, effort=0.01 * step, feedback_step=0,
                                     header=types.SimpleNamespace(stamp=stamp(step * 10**6)),
                                     sample_received=stamp(0))
    graph = {'/cpg_left/command': [info(UNKNOWN_NODE)],
             '/cpg_right/command': [info('cpg_right')]}
    node = types.SimpleNamespace(
        h=1e-3, walker=types.SimpleNamespace(k=0), get_clock=Clock,
        create_service=lambda *a: None,
        get_publishers_info_by_topic=lambda topic: graph[topic],
        get_logger=lambda: types.SimpleNamespace(info=lambda *a: None,
                                                 error=lambda *a: None),
        pub_diag=types.SimpleNamespace(publish=lambda *a: None))
    subs = [types.SimpleNamespace(topic_name='/cpg_%s/command' % leg,
                                  get_publisher_count=lambda leg=leg: len(
                                      graph['/cpg_%s/command' % leg]))
            for leg in ('left', 'right')]
    commands = types.SimpleNamespace(queued=lambda leg, step: False)
    for allowed, admitted_at_end in ((True, [0, 1, 2]), (False, [])):
        guard = SafetyGuard(node, ['left', 'right'], subs, 1.0, -1.0, SafetyParams())
        graph['/cpg_left/command'] = [info(UNKNOWN_NODE)]
        got = []

        def on_command(leg, m):
            if guard.admit(leg, m, commands, lambda s: s.ns, 10**6):
                got.append(m.step)
        for k in range(3):
            on_command('left', command(k))
        assert got == [] and guard.deferred == 3
        assert guard.sup.counts()['refused'] == 0             # held, not refused
        assert guard.publishers_ready(on_command).startswith('/cpg_left/command')
        assert guard.deferred == 3                             # still no name: still held
        graph['/cpg_left/command'] = [info('cpg_left' if allowed else 'probe')]
        # the loop's wait hands them back once it is ready; with another node it is not,
        # and the next command that arrives (walker_sim's _on_command) has them judged
        assert (guard.publishers_ready(on_command) == '') is allowed
        assert guard.deferred == (0 if allowed else 3)
        guard.readmit(on_command)
        assert got == admitted_at_end and guard.deferred == 0
        assert guard.sup.counts()['refused'] == (0 if allowed else 3)
