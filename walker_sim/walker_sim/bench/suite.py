"""`cpgwalk bench` without a part named: the integrator, the closed loop, the node graph and
recording, in one command, one table after the other (``--json``: one object with the
keys ``passive``, ``closed_loop``, ``graph``, ``bag``; ``--no-graph``: the last two null).

``--bag DIR`` instead times only the reading of that bag (:func:`.recording.reading`).
"""

import json

from walker_sim.bench import closed_loop, graph as graph_part, integrator, recording


def main(args) -> int:
    as_json = getattr(args, 'json', False)
    if getattr(args, 'bag', None):
        return recording.main_reading(args.bag, as_json)
    quick = getattr(args, 'quick', False)
    cases = integrator.run(quick)
    loop = closed_loop.run(quick)
    graph = bag = None
    if not getattr(args, 'no_graph', False):
        graph = graph_part.run(quick)
        bag = recording.run(quick, plain=graph.pop('_lockstep_run'))
    if as_json:
        print(json.dumps({'passive': cases, 'closed_loop': loop, 'graph': graph,
                          'bag': bag}))
        return 0
    integrator.print_table(cases)
    print()
    closed_loop.print_table(loop)
    if graph is not None:
        print()
        graph_part.print_table(graph)
        print()
        recording.print_table(bag)
    return 0
