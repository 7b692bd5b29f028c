"""`cpgwalk robustness`: the robustness studies of issue 20 (Sect. 4.2), figures (CSV +
PNG) and a claims table, on the sweep engine (Dask) as `cpgwalk figures`, with the same
options (:mod:`walker_sim.cli.sweep_command`)."""

from walker_sim.cli import sweep_command


def add_parser(sub):
    p = sub.add_parser('robustness', help='robustness studies (Sect. 4.2): GSN, largest '
                                          'steps and pushes, steps to fall, recovery, on Dask')
    sweep_command.add_arguments(
        p, only_metavar='robust_kh,robust_speed,robust_delay,robust_reflex',
        only_help='comma-separated studies by their figure: robust_kh (CPG against passive '
                  'across K_h), robust_speed (along the speed control by u0), robust_delay '
                  '(against tau_c, Fig. 9\'s rules of g_d), robust_reflex (the nonlinear '
                  'reflex against its gain, the CPG alone and passive walking); default: '
                  'all of them',
        claim_help='compute and print one claim alone (repeatable), e.g. gsn_passive, '
                   'steps_to_fall_cpg, more_robust_cpg, robustness_rises_with_stride, '
                   'velocity_feedback_walks_long_delays, step_down_reflex, '
                   'reflex_gain_push_forward; with --only, besides the figures',
        out_default='robustness', out_files='fig<key>.png/.csv, claims.md, claims.json',
        quick_help='one K_h, three u0, two delays per rule of g_d, three reflex gains, '
                   'few and short walks (CI): minutes on 2 workers')
    p.set_defaults(func=run)


def _command():
    """The studies' tables (the registry is imported when the command runs, not when the
    parser is built)."""
    from walker_sim.paper import robustness_registry as reg
    return sweep_command.SweepCommand(
        'robustness', figures=reg.FIGURES, claims=reg.CLAIMS, products=reg.PRODUCTS,
        title='Robustness claims (Sect. 4.2): passive and CPG walking')


def run(args):
    """The studies' figures and claims, computed on the sweep engine."""
    return sweep_command.run(args, _command())
