"""Marking the CPG's scalar functions for numba without importing numba.

The CPG's arithmetic (``cpg_core``, ``reflex``) is plain Python that the offline loops'
kernels (``walker_sim.loop.sampled_kernels``, ``coupled_kernels``) compile unchanged with
numba's ``register_jitable``. The CPG node itself calls them from Python and needs no
numba, whose import costs about a second of a core in every node start. So
:func:`jitable` only records a function (and returns it as it is, as ``register_jitable``
does); a kernel module calls :func:`register_with_numba` before it defines its compiled
functions, which registers every recorded function (and any recorded later at once).
"""

_MARKED = []
_REGISTER = None        # numba's register_jitable once register_with_numba has run


def jitable(fn):
    """Record ``fn`` for numba (registered now if a kernel module already asked)."""
    if _REGISTER is not None:
        _REGISTER(fn)
    else:
        _MARKED.append(fn)
    return fn


def register_with_numba() -> None:
    """Register the recorded functions with numba (``register_jitable``), once; a no-op
    after the first call. Kernel modules call it before their ``@njit`` definitions."""
    global _REGISTER
    if _REGISTER is not None:
        return
    from numba.extending import register_jitable
    for fn in _MARKED:
        register_jitable(fn)
    _MARKED.clear()
    _REGISTER = register_jitable
