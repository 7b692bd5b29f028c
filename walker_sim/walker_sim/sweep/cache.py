"""The sweep's cache: a point's key and where its result is stored.

Cache: ``<cache_dir>/<function>/<key[:2]>/<key>.pkl``, key = sha256 of the function's
qualified name, its parameters, the code version and, for a chain point, the key of the
point before it (the first one: the seed's fingerprint). The code version
(:func:`code_version`) is the sha256 of the sources the point's result depends on: every
module of walker_sim/core, walker_sim/loop, cpg_controller/core and of this package (how
a point is run: a failed chain point hands its state on), the function's own module and
the walker_sim modules that uses, transitively, as modules or by the names of their
functions and classes (e.g. the closed-loop solver, the paper's stated numbers). A change
in any of them computes the point again instead of serving a stale result.

Files are written atomically (:func:`store`): a file appears complete or not at all, so a
run stopped by Ctrl-C and started again computes only what is not there.
"""

import dataclasses
import hashlib
import json
import os
import pickle
import sys
import tempfile
import types
from typing import Callable, List, Optional

import numpy as np

from walker_sim.sweep.items import PointResult

HERE = os.path.dirname(os.path.abspath(__file__))
WALKER_SIM = os.path.dirname(HERE)
#: Source folders whose code decides the results of a point (the code version): the
#: model, the closed loop and this package.
CODE_DIRS = (os.path.join(WALKER_SIM, 'core'), os.path.join(WALKER_SIM, 'loop'), HERE)
#: Modules whose names start with this are followed from a point's module (the rest, the
#: standard library, numpy, numba, ..., are not the project's code).
FOLLOWED = 'walker_sim.'


# -- keys and the code version -----------------------------------------------------------

def _canonical(obj):
    """A JSON-able, order-independent form of obj for hashing (floats by repr)."""
    if isinstance(obj, dict):
        return {str(k): _canonical(v) for k, v in sorted(obj.items(), key=lambda kv: str(kv[0]))}
    if isinstance(obj, (list, tuple)):
        return [_canonical(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return {'ndarray': hashlib.sha256(np.ascontiguousarray(obj).tobytes()).hexdigest(),
                'shape': list(obj.shape), 'dtype': str(obj.dtype)}
    if isinstance(obj, (np.floating, float)):
        return repr(float(obj))
    if isinstance(obj, (np.integer, int, bool, str)) or obj is None:
        return obj.item() if isinstance(obj, np.generic) else obj
    if dataclasses.is_dataclass(obj):
        return {'dataclass': type(obj).__name__, 'fields': _canonical(dataclasses.asdict(obj))}
    raise TypeError('cannot fingerprint %r (%s)' % (obj, type(obj).__name__))


def fingerprint(obj) -> str:
    """sha256 of a canonical form of obj (dicts, lists, numbers, strings, arrays)."""
    return hashlib.sha256(json.dumps(_canonical(obj), sort_keys=True).encode()).hexdigest()


def func_name(func: Callable) -> str:
    return '%s.%s' % (func.__module__, func.__qualname__)


def source_files(func: Callable) -> List[str]:
    """The files the code version of ``func``'s points hashes, in a fixed order: those of
    the source folders, then ``func``'s module and the modules it uses
    (:func:`used_modules`)."""
    import cpg_controller.core
    dirs = list(CODE_DIRS) + [os.path.dirname(os.path.abspath(cpg_controller.core.__file__))]
    files = []
    for d in dirs:
        files += [os.path.join(d, f) for f in sorted(os.listdir(d)) if f.endswith('.py')]
    for m in used_modules(sys.modules.get(func.__module__)):
        path = getattr(m, '__file__', None)
        if path and os.path.abspath(path) not in files:
            files.append(os.path.abspath(path))
    return files


def used_modules(mod) -> List[types.ModuleType]:
    """``mod`` and the walker_sim modules it uses, transitively: those imported as modules
    and those whose functions or classes it imported by name (a point that calls the
    closed-loop solver through a module of the paper depends on what the solver imports
    too)."""
    out, todo = [], [mod] if mod is not None else []
    while todo:
        m = todo.pop()
        if m in out:
            continue
        out.append(m)
        for v in vars(m).values():
            if isinstance(v, types.ModuleType):
                dep = v
            elif isinstance(v, (types.FunctionType, type)):
                dep = sys.modules.get(getattr(v, '__module__', '') or '')
            else:
                continue
            if dep is not None and dep.__name__.startswith(FOLLOWED) and dep not in out:
                todo.append(dep)
    return out


def code_version(func: Callable) -> str:
    """sha256 over the sources the point's result depends on (see the module docstring)."""
    h = hashlib.sha256()
    for path in source_files(func):
        with open(path, 'rb') as f:
            h.update(os.path.basename(path).encode() + b'\0' + f.read())
    return h.hexdigest()


def point_key(func: Callable, params: dict, code: str, prev: str = '') -> str:
    return fingerprint({'func': func_name(func), 'params': params, 'code': code,
                        'prev': prev})


# -- the cache ----------------------------------------------------------------------------

def cache_path(cache_dir: str, func: Callable, key: str) -> str:
    return os.path.join(cache_dir, func_name(func), key[:2], key + '.pkl')


def load_cached(path: str) -> Optional[PointResult]:
    try:
        with open(path, 'rb') as f:
            res = pickle.load(f)
    except FileNotFoundError:
        return None
    except Exception:          # a damaged file: compute the point again
        return None
    res.cached = True
    return res


def store(path: str, res: PointResult) -> None:
    """Write atomically (a file appears complete or not at all)."""
    if not res.deterministic:
        return
    os.makedirs(os.path.dirname(path), exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=os.path.dirname(path), suffix='.tmp')
    try:
        with os.fdopen(fd, 'wb') as f:
            pickle.dump(dataclasses.replace(res, cached=False), f)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
