"""The reflex options of `cpgwalk closed-loop` (``cpg_controller.core.reflex``), checked
where they are typed; the reference is taken from the run's own CPG-only gait
(``loop.reflex_reference``) or read from a file."""

import json
import sys

from cpg_controller.core import reflex as rx
from cpgwalk_common.schema import ParamValueError, check_value, spec_map
from walker_sim.cli.validators import usage_error

#: option -> ReflexParams field
OPTIONS = (('--reflex-gain', 'reflex_k_p', 'K_P'), ('--reflex-gain-d', 'reflex_k_d', 'K_D'),
           ('--reflex-power', 'reflex_power', 'P'),
           ('--reflex-angle-scale', 'reflex_angle_scale', 'A'),
           ('--reflex-velocity-scale', 'reflex_velocity_scale', 'W'),
           ('--reflex-max', 'reflex_max', 'M'))


def _dest(option: str) -> str:
    return option.lstrip('-').replace('-', '_')


def add_arguments(p) -> None:
    """--reflex, its gains and shape, --reflex-reference, --save-reflex-reference."""
    g = p.add_argument_group('reflex (sampled coupling; docs/science/reflex.md)')
    g.add_argument('--reflex', action='store_true',
                   help='add the nonlinear reflex to each CPG\'s hip command, with the '
                        'recommended gains (the options below override them): zero on the '
                        'gait, growing as |e|^p with the leg\'s distance from it; the '
                        'reference is taken from this configuration\'s CPG-only gait '
                        '(%g s closed loop, about 10-40 s of computing) unless '
                        '--reflex-reference gives it' % _reference_duration())
    specs = spec_map(rx.ReflexParams)
    for option, field, metavar in OPTIONS:
        s = specs[field]
        g.add_argument(option, dest=_dest(option), default=None, metavar=metavar,
                       type=_typed(option, s),
                       help='%s [%s] (default %g; %s); needs --reflex'
                            % (s.meaning, s.unit, getattr(rx.RECOMMENDED, field),
                               s.allowed()))
    g.add_argument('--reflex-mode', choices=rx.MODES, default=None,
                   help='%s (default %s); needs --reflex'
                        % (specs['reflex_mode'].meaning, rx.RECOMMENDED.reflex_mode))
    g.add_argument('--reflex-reference', metavar='FILE.json', default=None,
                   help='read the reflex\'s reference (both legs\' phase frames and tables) '
                        'from FILE.json, as --save-reflex-reference writes it, instead of '
                        'taking it from the gait; needs --reflex')
    g.add_argument('--save-reflex-reference', metavar='FILE.json', default=None,
                   help='write the reference the reflex used to FILE.json; needs --reflex')


def _reference_duration() -> float:
    from walker_sim.loop import reflex_reference
    return reflex_reference.DURATION


def _typed(option, spec):
    def convert(text):
        try:
            return check_value(spec, float(text))
        except ValueError as e:
            msg = e.named(option) if isinstance(e, ParamValueError) else \
                '%s = %r is not a number; allowed: %s' % (option, text, spec.allowed())
            usage_error(msg)
    return convert


def params(args):
    """The ReflexParams of the arguments, or None without --reflex (an option of it given
    without --reflex is a usage error)."""
    given = {field: getattr(args, _dest(option)) for option, field, _ in OPTIONS
             if getattr(args, _dest(option)) is not None}
    if args.reflex_mode is not None:
        given['reflex_mode'] = args.reflex_mode
    if not args.reflex:
        if args.reflex_mode is not None:
            usage_error('--reflex-mode needs --reflex')
        for option, field, _ in OPTIONS:
            if field in given:
                usage_error('%s needs --reflex' % option)
        for option in ('--reflex-reference', '--save-reflex-reference'):
            if getattr(args, _dest(option)) is not None:
                usage_error('%s needs --reflex' % option)
        return None
    from cpgwalk_common.schema import replace
    return replace(rx.RECOMMENDED, **given)


def read_reference(path: str):
    """(right, left) ReflexReference from a JSON file; a bad file is a usage error."""
    try:
        with open(path) as f:
            d = json.load(f)
        return rx.ReflexReference.from_dict(d['right']), rx.ReflexReference.from_dict(d['left'])
    except (OSError, ValueError, KeyError, TypeError) as e:
        usage_error('--reflex-reference %s: not a reflex reference (%s)' % (path, e))


def write_reference(path: str, refs, meta: dict) -> None:
    """Write (right, left) references and ``meta`` to a JSON file."""
    d = dict(meta, right=refs[0].as_dict(), left=refs[1].as_dict())
    try:
        with open(path, 'w') as f:
            json.dump(d, f)
    except OSError as e:
        print('cpgwalk: --save-reflex-reference %s: %s' % (path, e), file=sys.stderr)


def configure(args, cfg):
    """``cfg`` with the reflex of the arguments (unchanged without --reflex) and the
    description of it for --json; a configuration without a CPG-only gait is a usage
    error (exit 2 would hide a fall: the caller reports it instead)."""
    p = params(args)
    if p is None:
        return cfg, None
    from walker_sim.loop import reflex_reference as rr
    if args.coupling != 'sampled' or args.fixed_point:
        usage_error('--reflex needs the sampled coupling (without --fixed-point): the '
                    'continuous coupling has no reflex yet')
    info = {'params': {k: getattr(p, k) for k in spec_map(rx.ReflexParams)}}
    if args.reflex_reference is not None:
        refs = read_reference(args.reflex_reference)
        info['reference'] = {'file': args.reflex_reference}
    elif repr(cfg) == repr(rr.LoopConfig()):       # (repr: NaN fields compare equal)
        # the paper's default run: its reference is built in (core.reflex_paper, made by
        # the same computation, scripts/make_reflex_reference.py), the nodes' too
        refs = (rx.paper_reference('right'), rx.paper_reference('left'))
        info['reference'] = {'from': 'the CPG-only gait', 'duration': rr.DURATION,
                             'rows': rr.ROWS, 'built_in': True}
    else:
        try:
            refs = rr.gait_reference(cfg)[:2]
        except rr.NoGait as e:
            raise SystemExit('cpgwalk: --reflex: %s' % e) from None
        info['reference'] = {'from': 'the CPG-only gait', 'duration': rr.DURATION,
                             'rows': rr.ROWS}
    if args.save_reflex_reference is not None:
        write_reference(args.save_reflex_reference, refs, {'config': info['reference']})
    return rr.with_reflex(cfg, p, refs), info
