"""The bisected limits (loop.limits, --limit): the edge of the survived sizes connected
to zero, survived at the limit and not just beyond it."""

import json

import pytest

from helpers import cli
from walker_sim.core.disturbance import Disturbance
from walker_sim.core.walker_params import WalkerParams
from walker_sim.loop import disturbed, limits, stride_map

PARAMS = WalkerParams(slope=2.6e-3, hip_stiffness=10.0)


def _synthetic(survived):
    return lambda x: limits.Trial(x, survived(x), '', survived(x))


def test_the_limit_is_the_edge_connected_to_zero_of_a_non_monotone_survival():
    # survives below 5.3 mm and again between 30 and 60 mm: the limit is the first edge
    lim = limits.bisect_limit('step_down', _synthetic(lambda x: x < 5.3e-3 or 30e-3 < x < 60e-3))
    lo, hi = lim.bracket
    assert lo < 5.3e-3 <= hi and hi - lo <= 1e-4 and lim.limit == lo
    assert [t.size for t in lim.trials[:4]] == [1e-3, 2e-3, 4e-3, 8e-3]
    # pushes to 1 % of the bracket's upper end
    lim = limits.bisect_limit('push_forward', _synthetic(lambda x: x < 3.7))
    lo, hi = lim.bracket
    assert lo < 3.7 <= hi and hi - lo <= 0.01 * hi and lim.unit == 'N'
    # a first size that fails: the bracket starts at 0
    assert limits.bisect_limit('step_up', _synthetic(lambda x: False), tol=1e-3).bracket[0] == 0.0
    # never fails: the largest allowed size, no upper end
    lim = limits.bisect_limit('push_backward', _synthetic(lambda x: True))
    assert lim.bracket[1] is None and lim.limit == limits.SETTINGS['push'][3]


def test_disturbance_of_signs_and_keeps_the_placement():
    place = Disturbance(step_at_stride=3, push_at_stride=4, push_phase=0.5, push_duration=0.2)
    assert limits.disturbance_of('step_down', 0.01, place).step == -0.01
    assert limits.disturbance_of('push_backward', 2.0, place).push == -2.0
    d = limits.disturbance_of('push_forward', 2.0, place)
    assert (d.push, d.push_at_stride, d.push_phase, d.push_duration) == (2.0, 4, 0.5, 0.2)
    with pytest.raises(ValueError, match='allowed: step_down'):
        limits.disturbance_of('sideways', 1.0, place)


def test_the_passive_step_down_limit_is_survived_and_just_beyond_it_is_not():
    """A coarse tolerance (1 mm) keeps it fast; the walks at both ends of the bracket,
    done again, give the same verdicts."""
    from walker_sim.loop import passive_gait
    g = passive_gait.find_passive_gait(PARAMS, max_strides=150).gait
    place = Disturbance(step_at_stride=2)
    lim = limits.bisect_limit('step_down', limits.passive_trial(PARAMS, g, 'step_down',
                                                                place, 20), tol=1e-3)
    lo, hi = lim.bracket
    assert 0.0 < lo < hi <= lo + 1e-3
    y0 = stride_map.full_state(g.z)
    at = disturbed.walk(PARAMS, y0, 23, Disturbance(step=-lo, step_at_stride=2), period_hint=g.T)
    beyond = disturbed.walk(PARAMS, y0, 23, Disturbance(step=-hi, step_at_stride=2),
                            period_hint=g.T)
    assert at.walks and len(at.strides) == 23
    assert not beyond.walks and beyond.kind in ('fall', 'stall')


@pytest.mark.parametrize('args, message', [
    (['passive', '--limit', 'step_down', '--step', '-0.01'], 'leave --step, --push and --rough'),
    (['passive', '--limit', 'sideways'], 'invalid choice'),
    (['closed-loop', '--limit', 'push_forward', '--coupling', 'continuous'],
     'needs the sampled coupling or --fixed-point'),
    (['closed-loop', '--limit', 'step_up', '--limit-strides', '0'], '--limit-strides = 0'),
])
def test_bad_limit_options_exit_2_with_one_line(capsys, args, message):
    code, out, err = cli(capsys, *args)
    lines = err.splitlines()
    assert code == 2 and message in err and (len(lines) == 1 or 'usage' in lines[0]), err


@pytest.mark.slow
def test_a_single_passive_run_shows_the_limit_survived_and_just_beyond_it_not(capsys):
    code, out, _ = cli(capsys, 'passive', '--hip-stiffness', '10', '--limit', 'step_up',
                       '--limit-strides', '20', '--json')
    d = json.loads(out)
    assert code == 0 and d['limit'] == d['limit_bracket'][0] > 0.0
    lo, hi = d['limit_bracket']
    assert hi - lo <= 1e-4 + 1e-12
    n = str(2 + 1 + 20)
    assert cli(capsys, 'passive', '--hip-stiffness', '10', '--step', repr(lo),
               '--strides', n)[0] == 0
    assert cli(capsys, 'passive', '--hip-stiffness', '10', '--step', repr(hi),
               '--strides', n)[0] == 1
