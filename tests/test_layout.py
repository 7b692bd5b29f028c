"""The layout's rules, checked on the code itself: the layer contracts (import-linter, the
contracts in ``.importlinter``), no import cycle between modules, and the size limits (no
function over 80 lines, no module over 600 lines, the numba kernel modules excepted)."""

import ast
import os
import pathlib
import shutil
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent
PACKAGES = {'cpgwalk_common': ROOT / 'cpgwalk_common' / 'cpgwalk_common',
            'cpg_controller': ROOT / 'cpg_controller' / 'cpg_controller',
            'walker_sim': ROOT / 'walker_sim' / 'walker_sim'}
MAX_FUNCTION = 80
MAX_MODULE = 600


def sources():
    for pkg, folder in PACKAGES.items():
        for path in sorted(folder.rglob('*.py')):
            yield pkg, path


def is_kernel_module(path: pathlib.Path) -> bool:
    """The numba kernel modules (compiled loops that cannot call Python helpers cheaply)."""
    return path.name.endswith('_kernels.py')


def test_layer_contracts_hold():
    exe = shutil.which('lint-imports')
    assert exe, 'import-linter is in requirements.txt; lint-imports must be on PATH'
    env = dict(os.environ)
    env['PYTHONPATH'] = os.pathsep.join([str(p.parent) for p in PACKAGES.values()]
                                        + [env.get('PYTHONPATH', '')])
    p = subprocess.run([exe, '--config', str(ROOT / '.importlinter'), '--no-cache'],
                       capture_output=True, text=True, cwd=ROOT, env=env, timeout=300)
    assert p.returncode == 0, p.stdout[-4000:] + p.stderr[-2000:]
    assert ' 0 broken' in p.stdout, p.stdout


def _import_graph():
    import grimp
    sys.path[:0] = [str(p.parent) for p in PACKAGES.values()]
    try:
        return grimp.build_graph(*PACKAGES, cache_dir=None)
    finally:
        del sys.path[:len(PACKAGES)]


def _cycles(graph):
    """Strongly connected components of more than one module (Tarjan, iterative)."""
    index, low, on, stack, out = {}, {}, set(), [], []
    counter = [0]
    for root in sorted(graph.modules):
        if root in index:
            continue
        work = [(root, iter(sorted(graph.find_modules_directly_imported_by(root))))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on.add(root)
        while work:
            node, it = work[-1]
            for nxt in it:
                if nxt not in graph.modules:
                    continue
                if nxt not in index:
                    index[nxt] = low[nxt] = counter[0]
                    counter[0] += 1
                    stack.append(nxt)
                    on.add(nxt)
                    work.append((nxt, iter(sorted(
                        graph.find_modules_directly_imported_by(nxt)))))
                    break
                if nxt in on:
                    low[node] = min(low[node], index[nxt])
            else:
                work.pop()
                if work:
                    low[work[-1][0]] = min(low[work[-1][0]], low[node])
                if low[node] == index[node]:
                    comp = []
                    while True:
                        m = stack.pop()
                        on.discard(m)
                        comp.append(m)
                        if m == node:
                            break
                    if len(comp) > 1:
                        out.append(sorted(comp))
    return out


def test_no_import_cycle():
    cycles = _cycles(_import_graph())
    assert not cycles, 'import cycles: %s' % cycles


def test_cycle_finder_finds_a_cycle():
    """The cycle finder itself, on a graph with a known cycle (a -> b -> c -> a, d -> a)."""
    class G:
        modules = {'a', 'b', 'c', 'd'}
        edges = {'a': {'b'}, 'b': {'c'}, 'c': {'a'}, 'd': {'a'}}

        def find_modules_directly_imported_by(self, m):
            return self.edges[m]
    assert _cycles(G()) == [['a', 'b', 'c']]


def long_definitions():
    out = []
    for _, path in sources():
        text = path.read_text()
        rel = path.relative_to(ROOT)
        n = text.count('\n')
        if n > MAX_MODULE and not is_kernel_module(path):
            out.append('%s: module of %d lines' % (rel, n))
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                if length > MAX_FUNCTION and not is_kernel_module(path):
                    out.append('%s:%d: %s of %d lines' % (rel, node.lineno, node.name, length))
    return out


def test_no_long_function_or_module():
    assert long_definitions() == []


def test_pure_code_not_in_ros_or_nodes_folders():
    """A module in a folder named ros/ or nodes/ is there because it talks to ROS: it
    imports rclpy or a message package (directly or through cpgwalk_common.ros)."""
    pure = []
    for _, path in sources():
        if not ({'ros', 'nodes'} & set(path.relative_to(ROOT).parts[2:-1])):
            continue
        if path.name == '__init__.py':
            continue
        text = path.read_text()
        if not any(w in text for w in ('rclpy', '_msgs', 'cpgwalk_common.ros')):
            pure.append(str(path.relative_to(ROOT)))
    assert pure == []
