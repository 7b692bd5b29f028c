"""The layout of the walker's vectors (pure: plain ints and names; importing it compiles
nothing): the state (13: x_h, y_h, theta_r, theta_l, their rates, then the work and energy
quadratures), the kernel's parameter vector and the switching functions. The model
(``walker_model``) and its compiled equations (``walker_kernels``) both read it from here.
"""

# the layout constants are plain ints; importing them does not compile anything
X_H, Y_H, TH_R, TH_L, VX_H, VY_H, OM_R, OM_L = range(8)
W_GROUND, W_HIP_R, W_HIP_L, E_ABS_R, E_ABS_L = range(8, 13)
N_DYN = 8
N_STATE = 13
G_YF_R, G_OM_R, G_VY_R, G_YF_L, G_OM_L, G_VY_L, G_SECTION, G_FALL = range(8)
N_EVENTS = 8
# The kernel's parameter vector p: the WalkerParams fields below, in this order, then the
# two hip inputs, the fall height and the disturbances (``core.disturbance``): each foot's
# floor level h_r, h_l [m] (perpendicular to the slope, relative to the level the walk
# started on) and the horizontal push F_x [N] on the hip (along x, the walking direction).
# All three are 0 on undisturbed ground, where they leave every result unchanged to the
# bit (x - 0.0 and x + 0.0 are exact). The P_* indices are derived from this one tuple, and
# param_vector() fills p from it, so the order cannot be written twice.
PARAM_FIELDS = ('hip_mass', 'foot_mass', 'leg_length', 'gravity', 'ground_stiffness',
                'ground_damping_y', 'ground_damping_x', 'omega_ground', 'slope',
                'hip_stiffness')
PARAM_NAMES = PARAM_FIELDS + ('tau_r', 'tau_l', 'fall_height', 'floor_r', 'floor_l', 'push_x')
N_PARAM = len(PARAM_NAMES)
(P_MH, P_MF, P_L, P_G, P_KY, P_BY, P_BX, P_OMG, P_ALPHA, P_KH, P_TAU_R, P_TAU_L,
 P_FALL, P_FLOOR_R, P_FLOOR_L, P_PUSH) = (PARAM_NAMES.index(name) for name in (
     'hip_mass', 'foot_mass', 'leg_length', 'gravity', 'ground_stiffness',
     'ground_damping_y', 'ground_damping_x', 'omega_ground', 'slope', 'hip_stiffness',
     'tau_r', 'tau_l', 'fall_height', 'floor_r', 'floor_l', 'push_x'))
#: an event kind beyond the integrator's three (radau_kernels.EV_SWITCH_LOG): a mode switch
#: that is also logged; WalkerModel(log_contacts=True) gives the feet's contact functions
#: this kind, so that every heel strike appears in the event log (see ``core.steps``)
EV_SWITCH_LOG = 3

EVENT_NAMES = ('foot_height_right', 'omega_minus_omegaG_right', 'foot_vy_right',
               'foot_height_left', 'omega_minus_omegaG_left', 'foot_vy_left',
               'section_theta_r_minus_theta_l', 'hip_below_fall_height')
