"""`cpgwalk cpg-frequency`: the endogenous frequency of the uncoupled CPG (Appendix C)."""

import json

from cpgwalk_common import exit_codes
from walker_sim.arg_types import finite_float
from walker_sim.cli.validators import usage_error


def add_parser(sub):
    p = sub.add_parser('cpg-frequency', help="the uncoupled CPG's endogenous frequency")
    p.add_argument('--u0', type=finite_float('--u0'), default=1.0,
                   help='tonic input u0 (the frequency does not depend on it)')
    p.add_argument('--json', action='store_true')
    p.set_defaults(func=run)


def run(args):
    from cpg_controller.core.cpg_core import endogenous_frequency
    from cpg_controller.core.cpg_params import CpgParams
    try:
        p = CpgParams(u0=args.u0)
    except ValueError as e:
        usage_error(e)
    f = endogenous_frequency(p)
    if args.json:
        print(json.dumps({'f_cpg': f, 'u0': p.u0}))
    else:
        print('endogenous frequency of the uncoupled CPG: f_CPG = %.4f 1/s (paper: 0.62)' % f)
    return exit_codes.OK
