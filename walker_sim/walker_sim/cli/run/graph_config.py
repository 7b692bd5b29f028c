"""The graph's parameters as the nodes declare them, and checks of what a user gives them.

`cpgwalk run` refuses to start (exit 2) when a parameter file or a ``--set`` names a node
that is not in the graph, a parameter that node does not declare (rcl would ignore it
silently: a misspelled ``cpg_rigth:`` section leaves that CPG on its defaults), or a value
the parameter's schema does not allow. Each problem is one line naming the file or option,
the node and key, and the nearest valid names. Cross-field rules (tau_c a whole number of
control periods, ...) are the nodes' own start-up checks; a node that refuses its
parameters makes `cpgwalk run` exit 2 too.
"""

from typing import Dict, List, Tuple

from cpg_controller.core.cpg_params import CpgParams
from cpg_controller.core.reflex import ReflexParams
from cpgwalk_common.schema import FieldSpec, check_value, specs
from cpg_controller.node_options import CpgNodeOptions
from cpgwalk_common.realtime_options import RealtimeOptions
from cpgwalk_common.params_file import (ParamFileError, flatten, load_params_file, nearest,
                                          parse_value)
from walker_sim.core.safety import SafetyParams
from walker_sim.core.walker_params import WalkerParams
from walker_sim.core.loop_timing import LoopTimingOptions
from walker_sim.node_options import (MonitorOptions, RecorderOptions, SimDisturbanceOptions,
                                     SimNodeOptions)

#: node name -> the core schemas it declares its parameters from
NODE_SCHEMAS = {
    'walker_sim': (SimNodeOptions, WalkerParams, LoopTimingOptions, SafetyParams,
                   SimDisturbanceOptions),
    'cpg_left': (CpgNodeOptions, CpgParams, ReflexParams),
    'cpg_right': (CpgNodeOptions, CpgParams, ReflexParams),
    'monitor': (MonitorOptions,),
    'recorder': (RecorderOptions,),
}
for _node in NODE_SCHEMAS:      # every node also declares its realtime settings (node_main)
    NODE_SCHEMAS[_node] += (RealtimeOptions,)
#: parameters rclpy declares on every node
BUILTIN = {'use_sim_time': bool, 'start_type_description_service': bool}


class ConfigError(ValueError):
    """One or more problems, one per line."""


def declared(node: str) -> Dict[str, Tuple[str, FieldSpec]]:
    """name -> (schema class name, spec) of the parameters ``node`` declares."""
    out = {}
    for cls in NODE_SCHEMAS[node]:
        for spec in specs(cls):
            out[spec.name] = (cls.__name__, spec)
    return out


def check_one(node: str, name: str, value, where: str) -> str:
    """'' when ``value`` is allowed for node's parameter ``name``, else the problem."""
    names = declared(node)
    if name in BUILTIN:
        ok = isinstance(value, BUILTIN[name])
        return '' if ok else '%s: %s = %r must be a %s' % (
            where, name, value, BUILTIN[name].__name__)
    if name not in names:
        near = nearest(name, list(names) + list(BUILTIN))
        return '%s: node %s declares no parameter %r%s' % (
            where, node, name, '; nearest: %s' % ', '.join(near) if near else
            '; it declares: %s' % ', '.join(sorted(names)))
    _, spec = names[name]
    try:
        check_value(spec, value, node)      # cpg_left.g_p, as a user names it
    except ValueError as e:
        return '%s: %s' % (where, e)
    return ''


def _node_of(key: str, nodes) -> List[str]:
    """The graph's nodes a parameter-file section applies to ('/**' all, '/name' one)."""
    k = key.strip('/')
    if k == '**':
        return list(nodes)
    k = k.split('/')[-1]
    return [k] if k in nodes else []


def check_params_file(path: str, nodes=tuple(NODE_SCHEMAS)) -> List[str]:
    """Every problem of a parameter file for a graph of ``nodes``; [] when it is fine."""
    try:
        data = load_params_file(path)
    except ParamFileError as e:
        return [str(e)]
    problems = []
    for key, section in data.items():
        targets = _node_of(str(key), nodes)
        if not targets:
            near = nearest(str(key).strip('/'), nodes)
            problems.append('%s: section %r is not a node of the graph%s' % (
                path, key, '; nearest: %s' % ', '.join(near) if near else
                '; nodes: %s, or /** for all' % ', '.join(nodes)))
            continue
        if not isinstance(section, dict) or not isinstance(
                section.get('ros__parameters'), dict) or set(section) != {'ros__parameters'}:
            problems.append('%s: section %r must hold exactly one mapping, ros__parameters'
                            % (path, key))
            continue
        for name, value in flatten(section['ros__parameters']).items():
            if name.startswith('qos_overrides.'):
                continue
            if isinstance(value, str):
                value = parse_value(value)    # rcl reads 1e9 as a double, YAML 1.1 not
            if len(targets) > 1:      # '/**': a name any node declares is fine
                checks = [check_one(n, name, value, path) for n in targets
                          if name in declared(n) or name in BUILTIN]
                if not checks:
                    problems.append('%s: section %r: no node of the graph declares %r'
                                    % (path, key, name))
                problems += [c for c in checks if c]
            else:
                msg = check_one(targets[0], name, value, '%s: section %r' % (path, key))
                if msg:
                    problems.append(msg)
    return problems


#: parameters that must be the same on several nodes: the walker keeps one delay line and
#: one control period for both legs (a CPG with another tau_c sends commands stamped for
#: other samples, refused forever as wrong_stamp), the monitor's tau_c is the budget
#: the slack is measured against, and a CPG on another command interface than the walker
#: sends what the walker does not read (the graph never connects)
SHARED = (('tau_c', ('cpg_left', 'cpg_right', 'monitor')),
          ('control_period', ('walker_sim', 'cpg_left', 'cpg_right')),
          ('command_interface', ('walker_sim', 'cpg_left', 'cpg_right')))


def effective(node: str, name: str, path: str, items: List[str]):
    """(value, where it came from) of ``node``'s parameter ``name`` as the graph will
    start: the schema's default, then the parameter file (a ``/**`` section, then the
    node's own), then the ``--set`` items in order (the last wins, as rcl reads ``-p``)."""
    _, spec = declared(node)[name]
    value, source = spec.default, 'default'
    try:
        data = load_params_file(path)
    except ParamFileError:
        data = {}
    for key, section in sorted(data.items(), key=lambda kv: str(kv[0]).strip('/') != '**'):
        if node in _node_of(str(key), NODE_SCHEMAS) and isinstance(section, dict):
            params = flatten(section.get('ros__parameters') or {})
            if name in params:
                value, source = params[name], path
    for it in items or []:
        key, _, text = it.partition('=')
        if key == '%s.%s' % (node, name):
            value, source = parse_value(text), '--set %s' % it
    if isinstance(value, str):
        value = parse_value(value)
    return value, source


def check_shared(path: str, items: List[str]) -> List[str]:
    """A problem for each parameter of :data:`SHARED` whose nodes would start with
    different values; [] when they agree."""
    problems = []
    for name, nodes in SHARED:
        got = [(n,) + effective(n, name, path, items) for n in nodes]
        if len({v for _, v, _ in got}) > 1:
            problems.append('%s differs between the nodes: %s; allowed: the same value on %s '
                            '(e.g. %s)' % (name, ', '.join(
                                '%s.%s = %r (%s)' % (n, name, v, src) for n, v, src in got),
                                ', '.join(nodes), ' '.join(
                                    '--set %s.%s=%r' % (n, name, got[0][1]) for n in nodes)))
    return problems


def check_sets(items: List[str], nodes=tuple(NODE_SCHEMAS)) -> List[str]:
    """Every problem of ``--set node.param=value`` items; [] when they are fine."""
    problems = []
    for it in items or []:
        key, _, text = it.partition('=')
        node, _, name = key.partition('.')
        if node not in nodes or not name:
            continue          # the syntax and the node are checked by parse_sets
        value = parse_value(text)
        msg = check_one(node, name, value, '--set %s' % it)
        if msg:
            problems.append(msg)
    return problems
