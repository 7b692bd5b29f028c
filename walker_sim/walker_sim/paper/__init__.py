"""The paper's figures and claims (Verdaasdonk, Koopman and van der Helm 2009, Sect. 3),
computed by `cpgwalk figures` on the sweep engine (:mod:`walker_sim.sweep`).

Where to look:

* the paper's stated numbers, each once: :mod:`~walker_sim.paper.numbers`;
* which module computes which figure, and the lists of every product, figure and claim:
  :mod:`~walker_sim.paper.registry`;
* one figure module per figure or group (its products, CSV rows, plot and claims):
  ``slope`` (Fig. 3), ``route_to_chaos`` (Fig. 4), ``hip_stiffness`` (Fig. 5), ``fig6``,
  ``speed_matched`` (Figs. 7, 8), ``delay`` (Fig. 9), ``speed_control`` (Fig. 10, Sect.
  3.3), ``closed_loop_base`` (the seed the closed-loop figures share);
* the point functions the sweep runs on its workers (the numerics): ``passive_orbits``,
  ``slope_points`` (Figs. 3, 5), ``bifurcation_points`` (Fig. 4), ``closed_loop_points``
  (Figs. 6 to 10);
* running: :mod:`~walker_sim.paper.figures` (the products level by level, the CSV and
  PNG files) and :mod:`~walker_sim.paper.claims` (the claims table);
* the registry's entry types: :mod:`~walker_sim.paper.entries`; axis helpers:
  :mod:`~walker_sim.paper.axes`.
"""
