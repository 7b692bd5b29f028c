"""`cpgwalk run`: start the node graph as four processes, follow it, stop it cleanly.

Starts ``monitor``, ``cpg_left``, ``cpg_right`` and ``walker_sim`` from the installed
executables (``install/<pkg>/lib/<pkg>/<exe>``, what ``ros2 run <pkg> <exe>`` runs), each in
its own process group, on ``$ROS_DOMAIN_ID`` or else on a free domain it finds (printed,
so other tools can attach), discovery limited to localhost unless ``--discovery subnet``.
A small node of its own follows ``/gait/metrics`` and ``/diagnostics``: it prints every
stride as it arrives and a summary at the end. It stops every process it started when
walker_sim has finished, on Ctrl-C or SIGTERM, and when any node dies (then with exit
code 3 and the node's name). The walker falling or stalling is a result, not a failure:
exit code 1, like ``cpgwalk closed-loop``.

The parts, each usable (and tested) on its own:

* :mod:`.plan` (no ROS): every argument checked and translated into what the processes
  get (parameter file, ``-p`` arguments per node, environment, domain, log and bag
  folders); a bad one raises ``PlanError`` with its exit code, nothing started. It uses
  :mod:`.graph_config` (the parameter files and ``--set`` checked against the nodes'
  schemas) and :mod:`.deploy` (the realtime, respawn and security options), and, without
  ``$ROS_DOMAIN_ID``, ``cpgwalk_common.ros.domain`` for a free domain;
* :mod:`.processes` (no ROS): the children (``Child``, ``Graph``): started, watched,
  sampled for CPU time, stopped;
* :mod:`.watcher`: the rclpy node that collects the strides, the diagnostics and
  walker_sim's final report and outcome;
* :mod:`.supervisor`: starts the graph, waits until it is connected, drives the lifecycle
  with ``--lifecycle`` (:mod:`.lifecycle_manager`), follows it until walker_sim ends, a
  node dies or a signal comes, stops it, and returns an ``Outcome``;
* :mod:`.report` (no ROS): the ``--json`` object and the text summary from the outcome
  and the watcher's data.

The command itself (parse, plan, rclpy, supervise, report) is
:func:`walker_sim.cli.commands.run.run`.
"""
