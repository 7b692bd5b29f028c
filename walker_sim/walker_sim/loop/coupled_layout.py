"""The layout of the coupled model's vectors (walker + two CPGs; pure, compiles nothing):
the state (23: the walker's 8 dynamic states, each CPG's 5, the 5 quadratures) and the
parameter vector (the walker's, then the loop's switches, both CPGs' parameters and the
delay history's segments). The model (``coupled_model``) and its compiled right-hand side
(``coupled_kernels``) both read it from here.
"""

from cpg_controller.core import cpg_core
from walker_sim.core import walker_model as wm

CPG_R = 8                     # first CPG state of the right leg
CPG_L = 13
Q0 = 18                       # first quadrature
W_GROUND, W_HIP_R, W_HIP_L, E_ABS_R, E_ABS_L = range(Q0, Q0 + 5)
N_DYN = 8
N_STATE = 23

# parameter vector: the walker's 13, then
P_CLOSED = wm.N_PARAM          # 1: apply the CPG moments, 0: open loop (CPG driven only)
P_SIGN = P_CLOSED + 1          # generalized force on theta_j per unit M_j
P_TAU_C = P_CLOSED + 2         # [s]
P_CPG_R = P_CLOSED + 3         # cpg_core.PARAM_NAMES order, 11 numbers
P_CPG_L = P_CPG_R + cpg_core.N_PARAM
P_HIST = P_CPG_L + cpg_core.N_PARAM   # theta_r, omega_r, theta_l, omega_l before t = 0
P_NSEG = P_HIST + 4
P_SEG = P_NSEG + 1             # segments follow, SEG_LEN numbers each
SEG_LEN = 18                   # t0, h, [th_r, th_l, om_r, om_l] at t0, q0, q1, q2 (4 each)
# columns of the walker state the delay reads, in segment order
HIST_COLUMNS = (wm.TH_R, wm.TH_L, wm.OM_R, wm.OM_L)
