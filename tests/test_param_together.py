"""`cpgwalk param set cpg_left,cpg_right NAME VALUE` changes both legs at one period: the
protocol of ``cli.commands.param._set_together`` against nodes that follow the CPG node's
own staging rule (``core.ramp.stage``), with their samples advancing as a loaded host would
advance them between two requests. No ROS: the nodes are stand-ins that answer at once."""

import time
import types

import pytest

from cpg_controller.core.ramp import stage
from walker_sim.cli.commands import param


class Node:
    """A CPG node's parameter side: ``next_sample``, the waiting change, and the sample each
    change applied from. ``jump``: samples it steps on receiving each request (how far it
    runs ahead while the tool talks to the other node)."""

    def __init__(self, name, jump=0, clock=None):
        self.name, self.jump = name, list(jump) if isinstance(jump, (list, tuple)) else [jump]
        self.clock = {'k': 1000} if clock is None else clock   # shared: one sim clock
        self.next_sample = self.clock['k']
        self.waiting = None
        self.last_applied = None
        self.value = 1.0
        self.applied = []           # (sample, value) of every change applied

    def step_to(self, k):
        """Step the samples up to k - 1: a waiting change applies at its sample."""
        w = self.waiting
        if w is not None and self.next_sample <= w.sample < k:
            self.applied.append((w.sample, dict(w.changes)['u0']))
            self.last_applied, self.waiting = w.sample, None
        self.next_sample = max(self.next_sample, k)
        self.clock['k'] = max(self.clock['k'], self.next_sample)

    def request(self, params):
        self.clock['k'] += self.jump.pop(0) if self.jump else 0
        self.step_to(self.clock['k'])
        at = next((p.value for p in params if p.name == 'apply_from_sample'), -1)
        changes = [(p.name, p.value) for p in params if p.name != 'apply_from_sample']
        if changes:
            changes = [('u0', changes[0][1])]
        w, why = stage(self.waiting, at, self.next_sample, changes, None, None,
                       self.last_applied)
        if w is not None:
            self.waiting = w
            if at < 0:          # at once
                self.step_to(self.next_sample + 1)
        return types.SimpleNamespace(successful=w is not None, reason=why)

    # the parameter client's calls, answered at once
    def get_parameters(self, names):
        from rcl_interfaces.msg import ParameterValue
        return types.SimpleNamespace(values=[ParameterValue(type=3, double_value=1e-3)])

    def set_parameters_atomically(self, params):
        return types.SimpleNamespace(result=self.request(params))

    def set_parameters(self, params):
        return types.SimpleNamespace(results=[self.request(params)])


def together(monkeypatch, capsys, *nodes):
    by = {n.name: n for n in nodes}

    def clock(s):       # /clock: the walker's sim time, at the foremost node, 1 s per s
        now, m = time.monotonic(), max(n.next_sample for n in nodes) * 1e-3
        return [(m - 0.1, now - 0.1), (m, now)]
    monkeypatch.setattr(param, '_clock_samples', clock)
    s = types.SimpleNamespace(client=lambda t: by[t], answer=lambda fut, t, what: fut)
    try:
        code = param._set_together(s, list(by), 'u0', 2.0)
    except param._Failed as e:
        return e.code, str(e)
    return code, capsys.readouterr().out


def test_both_nodes_in_time_change_from_one_sample(monkeypatch, capsys):
    left, right = Node('cpg_left'), Node('cpg_right')
    code, out = together(monkeypatch, capsys, left, right)
    k = int(out.rsplit('applied from sample', 1)[1].split()[0])
    assert code == 0 and k > 1000
    for n in (left, right):
        n.step_to(k + 10)
        assert n.applied == [(k, 2.0)]


def test_a_node_reached_late_gets_a_later_sample_and_the_other_moves_to_it(monkeypatch,
                                                                            capsys):
    # right runs 5000 samples ahead before it answers the first request: past the first k
    left, right = Node('cpg_left'), Node('cpg_right', jump=[5000, 0])
    code, out = together(monkeypatch, capsys, left, right)
    k = int(out.rsplit('applied from sample', 1)[1].split()[0])
    assert code == 0 and k > 6000
    for n in (left, right):
        n.step_to(k + 10)
        assert n.applied == [(k, 2.0)]      # one change each, from the same sample


def test_a_node_that_applied_the_first_sample_is_named_and_the_value_still_set_on_all(
        monkeypatch, capsys):
    # left passes its first k while right is asked: right is late, left cannot be moved
    left, right = Node('cpg_left', jump=[0, 5000]), Node('cpg_right', jump=[5000])
    code, why = together(monkeypatch, capsys, left, right)
    assert code == 4
    (k1, v1), = left.applied
    assert v1 == 2.0 and 'cpg_left from sample %d' % k1 in why
    k2 = right.waiting.sample           # right took it for the second k
    assert 'not at one period' in why and 'cpg_right from sample %d' % k2 in why
    right.step_to(k2 + 10)
    assert right.applied == [(k2, 2.0)]     # set on both: the values agree


def test_nodes_that_run_ahead_of_every_sample_tried_are_set_at_once_and_named(monkeypatch,
                                                                            capsys):
    left, right = Node('cpg_left'), Node('cpg_right', jump=[10 ** 7] * 5)
    code, why = together(monkeypatch, capsys, left, right)
    assert code == 4 and 'cpg_right at once' in why
    k = left.waiting.sample
    assert 'cpg_left from sample %d' % k in why
    for n in (left, right):
        n.step_to(max(k, right.next_sample) + 10)
        assert [v for _, v in n.applied] == [2.0]


@pytest.mark.parametrize('reason', ['read-only', 'wrong parameter type'])
def test_any_other_refusal_is_the_error(monkeypatch, capsys, reason):
    left, right = Node('cpg_left'), Node('cpg_right')
    left.request = lambda params: types.SimpleNamespace(successful=False, reason=reason)
    right.request = left.request
    code, why = together(monkeypatch, capsys, left, right)
    assert code == 2 and why == 'setting u0 failed: cpg_left: %s' % reason


def test_legs_on_one_clock_reached_too_late_are_reported_as_changed_apart(monkeypatch,
                                                                         capsys):
    """Both CPGs step from the walker's one clock: when the second is reached past k, the
    first has applied k already, so the change cannot be made at one period. The tool
    says so (exit 4, each leg's sample) instead of printing success."""
    clock = {'k': 1000}
    left = Node('cpg_left', clock=clock)
    right = Node('cpg_right', jump=[5000], clock=clock)
    code, why = together(monkeypatch, capsys, left, right)
    assert code == 4 and 'successful' not in why
    (k1, _), = left.applied
    assert 'u0 = 2.0 not at one period: cpg_left from sample %d' % k1 in why
    right.step_to(clock['k'] + 10 ** 6)
    (k2, _), = right.applied
    assert k2 > k1 and ('cpg_right from sample %d' % k2 in why
                        or 'cpg_right at once' in why)


def test_a_failure_after_one_node_took_the_change_says_where_it_still_waits(monkeypatch,
                                                                           capsys):
    left, right = Node('cpg_left'), Node('cpg_right')
    right.request = lambda params: types.SimpleNamespace(successful=False, reason='boom')
    code, why = together(monkeypatch, capsys, left, right)
    assert code == 2 and why == ('setting u0 failed: cpg_right: boom; the change still '
                                 'waits on cpg_left for sample %d' % left.waiting.sample)
