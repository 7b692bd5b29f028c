# Internal state of one leg's Matsuoka CPG (flexor/extensor half-centres) at one sample,
# for bags and plots. Paper: Verdaasdonk, Koopman, van der Helm 2009, Appendix C.
#
# Fields:
#   header          stamp = sim time of the sample; frame_id unused
#   leg             'left' or 'right'
#   u_flexor        flexor membrane state u_F [-] (dimensionless)
#   v_flexor        flexor adaptation (fatigue) state v_F [-]
#   u_extensor      extensor membrane state u_E [-]
#   v_extensor      extensor adaptation (fatigue) state v_E [-]
#   phi             leaky integral of the leg angle, Eq. C.5 [rad s]
#   y_flexor        flexor output y_F = max(0, u_F) [-]
#   y_extensor      extensor output y_E = max(0, u_E) [-]
#   theta_delayed   leg angle used as feedback, taken at t - tau_c [rad]
#   omega_delayed   leg angular velocity used as feedback, taken at t - tau_c [rad/s]
#   phi_delayed     leg-angle integral used as feedback, taken at t - tau_c [rad s]
#   feedback        g_p theta + g_d omega + g_i phi (delayed values) as it enters
#                   Eq. C.1 / C.3 [-]
#   moment          hip moment produced from the outputs [N m]

std_msgs/Header header

string leg                  # 'left' | 'right'

float64 u_flexor            # [-]
float64 v_flexor            # [-]
float64 u_extensor          # [-]
float64 v_extensor          # [-]
float64 phi                 # [rad s]

float64 y_flexor            # [-]
float64 y_extensor          # [-]

float64 theta_delayed       # [rad]
float64 omega_delayed       # [rad/s]
float64 phi_delayed         # [rad s]
float64 feedback            # [-]

float64 moment              # [N m]
