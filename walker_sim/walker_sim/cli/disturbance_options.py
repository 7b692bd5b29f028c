"""The disturbance options `cpgwalk passive` and `cpgwalk closed-loop` share: a floor step,
a push, rough ground (``core.disturbance``), checked where they are typed."""

from walker_sim.arg_types import float_in, int_at_least
from walker_sim.core import disturbance as dm
from walker_sim.loop import limits
from walker_sim.cli.validators import usage_error

#: default stride of a step or a push: two undisturbed strides first
DEFAULT_AT_STRIDE = 2


def add_arguments(p, what: str) -> None:
    """--step, --step-at-stride, --push, --push-duration, --push-at-stride, --push-phase,
    --rough, --seed; ``what`` says where stride 0 is ('the first stride on the gait')."""
    g = p.add_argument_group('disturbances (strides counted from %s)' % what)
    g.add_argument('--step', type=float_in('--step', '|D| <= %g m (one leg length)'
                                           % dm.MAX_STEP, lambda v: abs(v) <= dm.MAX_STEP),
                   default=0.0, metavar='D',
                   help='a step in the floor of D [m] perpendicular to the slope, negative '
                        'down: the footfall assigned at the --step-at-stride stride\'s '
                        'section crossing (the swing foot, mid-swing) and all after it are '
                        'D above the level before (default 0: none)')
    g.add_argument('--step-at-stride', type=int_at_least('--step-at-stride', 0),
                   default=DEFAULT_AT_STRIDE, metavar='N',
                   help='the stride of the step (default %d)' % DEFAULT_AT_STRIDE)
    g.add_argument('--push', type=float_in('--push', '|F| <= %g N' % dm.MAX_PUSH,
                                           lambda v: abs(v) <= dm.MAX_PUSH),
                   default=0.0, metavar='F',
                   help='a horizontal force F [N] on the hip, along the walking direction '
                        '(negative: backwards) (default 0: none)')
    g.add_argument('--push-duration', type=float_in('--push-duration', '0 < S <= 10 s',
                                                    lambda v: 0.0 < v <= 10.0),
                   default=0.1, metavar='S', help='how long the push lasts [s] (default 0.1)')
    g.add_argument('--push-at-stride', type=int_at_least('--push-at-stride', 0),
                   default=DEFAULT_AT_STRIDE, metavar='N',
                   help='the stride in which the push starts (default %d)' % DEFAULT_AT_STRIDE)
    g.add_argument('--push-phase', type=float_in('--push-phase', '0 <= P < 1',
                                                 lambda v: 0.0 <= v < 1.0),
                   default=0.0, metavar='P',
                   help='when the push starts: P times the previous stride\'s period after '
                        'the stride\'s section crossing, 0 <= P < 1 (default 0)')
    g.add_argument('--rough', type=float_in('--rough', '0 <= SIGMA <= %g m' % dm.MAX_ROUGH,
                                            lambda v: 0.0 <= v <= dm.MAX_ROUGH),
                   default=0.0, metavar='SIGMA',
                   help='rough ground: each footfall SIGMA [m] (standard deviation, i.i.d. '
                        'normal) above or below the previous one (default 0: level)')
    g.add_argument('--seed', type=int_at_least('--seed', 0), default=0, metavar='N',
                   help='seed of the rough ground (default 0)')


def add_metric_arguments(p, gait: str, extra: str = '') -> None:
    """--gsn, --limit, --limit-strides; ``gait`` says which gait the GSN is computed at,
    ``extra`` what else survival needs."""
    g = p.add_argument_group('robustness metrics')
    g.add_argument('--gsn', action='store_true',
                   help='the Gait Sensitivity Norm of %s: the standard deviation of the '
                        'step time, the stride length and the speed per metre of '
                        'floor-height difference per footfall (i.i.d. rough ground, '
                        'sigma -> 0), from the linearised stride map and a discrete '
                        'Lyapunov equation; --json adds `gsn`' % gait)
    g.add_argument('--limit', choices=limits.KINDS, default=None,
                   help='bisect the largest step down or up [m] (to 0.1 mm) or push '
                        'forward or backward [N] (to 1 %%%%) that the gait survives, placed '
                        'as --step-at-stride, --push-at-stride, --push-phase and '
                        '--push-duration place it: sizes 1 mm (1 N), doubled until one is '
                        'not survived, then bisection of that bracket (the edge of the '
                        'survived sizes connected to zero: survival is not monotone); '
                        'survived = no fall or stall within --limit-strides strides after '
                        'the disturbance\'s stride%s; --json adds `limit` and '
                        '`limit_bracket`' % extra)
    g.add_argument('--limit-strides', type=int_at_least('--limit-strides', 1),
                   default=limits.STRIDES_AFTER, metavar='K',
                   help='strides after the disturbance\'s stride that --limit\'s walks '
                        'must survive (default %d)' % limits.STRIDES_AFTER)


def limit_placement(args, dist: dm.Disturbance) -> dm.Disturbance:
    """The placement of --limit's disturbance; a magnitude given with it is a usage
    error."""
    if dist.active:
        usage_error('--limit %s bisects the size itself: leave --step, --push and --rough '
                    'at 0 (given: step %g, push %g, rough %g)'
                    % (args.limit, dist.step, dist.push, dist.rough))
    return dist


def disturbance(args, leg_length: float) -> dm.Disturbance:
    """The Disturbance of the arguments; a step beyond the leg length is a usage error."""
    if abs(args.step) > leg_length:
        usage_error('--step = %g is out of range; allowed: |D| <= %g m (the leg length)'
                    % (args.step, leg_length))
    try:
        return dm.Disturbance(step=args.step, step_at_stride=args.step_at_stride,
                              push=args.push, push_duration=args.push_duration,
                              push_at_stride=args.push_at_stride, push_phase=args.push_phase,
                              rough=args.rough, seed=args.seed)
    except ValueError as e:       # not reachable through the typed options; kept one line
        usage_error(e)



#: the options' names (argparse dests) -> walker_sim's parameters
#: (``node_options.SimDisturbanceOptions``)
NODE_PARAMS = (('step', 'step'), ('step_at_stride', 'step_at_stride'), ('push', 'push'),
               ('push_duration', 'push_duration'), ('push_at_stride', 'push_at_stride'),
               ('push_phase', 'push_phase'), ('rough', 'rough_sigma'), ('seed', 'rough_seed'))


def node_params(args) -> list:
    """walker_sim's ``-p name:=value`` arguments for the disturbance options (`cpgwalk
    run`): none when no disturbance is on, so an undisturbed run starts as before."""
    if not (getattr(args, 'step', 0.0) or getattr(args, 'push', 0.0)
            or getattr(args, 'rough', 0.0)):
        return []
    out = []
    for dest, name in NODE_PARAMS:
        v = getattr(args, dest)
        out += ['-p', '%s:=%r' % (name, float(v) if isinstance(v, float) else int(v))]
    return out
