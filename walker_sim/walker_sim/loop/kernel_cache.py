"""Fill numba's on-disk kernel cache in one process: ``python -m walker_sim.loop.kernel_cache``.

numba compiles a kernel the first time a process calls it and writes it to the cache
(``NUMBA_CACHE_DIR``, keyed by the kernel sources in ``scripts/env.sh``). Processes that
start together on an empty cache (the nodes of a first run, a figure set's workers, the
test suite's workers) each compile the same kernels, about a minute of a core apiece.
``scripts/setup`` runs this once per kernel-source version instead: every later process
loads the kernels from the cache.

Each entry point the commands use is called once on a tiny problem: the sampled and the
continuous closed loop, the passive gait's stride map, the walker_sim node's period
step, and the integrator with the walker's own Jacobian.
"""

import os
import sys
import time

#: the file in the cache folder that says it was filled for these sources
MARKER = 'filled'


def fill() -> None:
    """Call every cached kernel once (compiling those not in the cache)."""
    import numpy as np
    from cpg_controller.core.cpg_params import CpgParams
    from walker_sim.core.radau import Radau
    from walker_sim.core.walker_model import WalkerModel
    from walker_sim.core.walker_params import WalkerParams
    from walker_sim.core.walker_stepper import WalkerStepper
    from walker_sim.loop import closed_loop as cl
    from walker_sim.loop.config import LoopConfig
    walker = WalkerParams(slope=0.0, hip_stiffness=10.0)
    for coupling in ('sampled', 'continuous'):
        cfg = LoopConfig(walker=walker, cpg_right=CpgParams(), cpg_left=CpgParams(),
                         warmup=0.05, coupling=coupling)
        cl.run(cfg, 0.05)
    y0, _ = cl.initial_walker_state(LoopConfig(walker=walker, warmup=0.05))
    WalkerStepper(walker, 1e-3, y0, bound=False).step(0.0, 0.0)
    model = WalkerModel(walker)
    integ = Radau(model, analytic_jac=True)
    integ.reset(0.0, np.asarray(y0, float), model.param_vector())
    integ.advance(1e-3, model.param_vector())


def main(argv=None) -> int:
    folder = os.environ.get('NUMBA_CACHE_DIR')
    marker = os.path.join(folder, MARKER) if folder else None
    if marker and os.path.exists(marker):
        return 0
    t0 = time.process_time()
    fill()
    if marker:
        os.makedirs(folder, exist_ok=True)
        with open(marker, 'w') as f:
            f.write('%.1f s of CPU\n' % (time.process_time() - t0))
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv[1:]))
