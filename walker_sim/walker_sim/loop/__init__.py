"""The walker's gaits beyond one control period (pure: no ROS).

Below analysis and the nodes, above the core: the closed loop of walker and two CPGs
(``closed_loop``: config, warm start, sampled and continuous couplings, their compiled
drivers), the passive walker's Poincare stride map with its fixed points and Floquet
multipliers (``stride_map``, ``passive_gait``), and the closed loop's (``coupled_stride_map``,
``coupled_newton``, ``coupled_jacobian``, ``coupled_fixed_point``). The walker_sim node uses
the warm start; analysis uses all of it. Importing this package compiles nothing.
"""
