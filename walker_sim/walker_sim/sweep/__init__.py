"""Parameter sweeps: every point a task on Dask, every result cached on disk.

* :mod:`~walker_sim.sweep.items`: a sweep's items (Task, Chain), a point's result and
  PointFailure, the exception a point function raises for an outcome;
* :mod:`~walker_sim.sweep.engine`: :class:`~walker_sim.sweep.engine.Sweep`, which plans
  the items, loads what is cached and runs the rest on a cluster (or inline);
* :mod:`~walker_sim.sweep.cache`: the point's key (its parameters and the code version of
  the sources it depends on) and the cache files;
* :mod:`~walker_sim.sweep.worker`: what runs on a worker (one point, the warm-up);
* :mod:`~walker_sim.sweep.continuation`: a passive gait continued across parameters in
  one process.

Nothing here knows the paper: its figures (:mod:`walker_sim.paper`) hand the sweep point
functions and their parameters.
"""
