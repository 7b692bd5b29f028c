# Gait metrics of one completed stride, published by the monitor on /gait/metrics.
# Definitions follow the paper (Verdaasdonk, Koopman, van der Helm 2009, Sections 2.3, 3).
#
# Fields:
#   header               stamp = sim time at the end of the stride; frame_id unused
#   stride_index         running stride number, from 0 [-]
#   t_start, t_end       sim time at the start / end of the stride [s]
#   stride_length        S, distance travelled by the hip over the stride [m]
#   stride_period        T = t_end - t_start [s]
#   speed                v = S / T [m/s]
#   stride_frequency     1 / T [1/s]
#   work_right/left      net work of that hip moment over the stride, int M_j omega_j dt [J]
#   work                 W, net hip work of both legs over the stride [J]
#   energy_right/left    expenditure of that hip, int |M_j omega_j| dt over the stride [J]
#   energy_expenditure   E_exp = energy_right + energy_left, Eq. 2 [J]
#   efficiency           eta = 100 W / E_exp, Eq. 1 [%]
#   cost_per_distance    E_m = E_exp / (S (2 m_f + m_h)), Eq. 3 [J/(kg m)]
#   latency_state_p50/p99    transport latency sim -> CPG (state stamp to receipt),
#                            median / 99th percentile over the stride [s]
#   latency_command_p50/p99  transport latency CPG -> sim (command computed to receipt),
#                            median / 99th percentile over the stride [s]
#   round_trip_p50/p99   sample published -> command computed from it received by the
#                        walker, median / 99th percentile over the stride [s]
#   slack_min            smallest margin left inside tau_c: tau_c minus the worst round
#                        trip seen in the stride [s]
#   deadline_misses      commands that arrived after the period they apply to, in the stride [-]
#   converged            true once T, S and E_exp are each estimated to be within the
#                        monitor's convergence_tol (relative) of their limit, from the
#                        decay of the last strides (walker_sim/core/gait_metrics.py) [-]

std_msgs/Header header

uint32 stride_index         # [-]
float64 t_start             # [s]
float64 t_end               # [s]

float64 stride_length       # S [m]
float64 stride_period       # T [s]
float64 speed               # v [m/s]
float64 stride_frequency    # [1/s]

float64 work_right          # [J]
float64 work_left           # [J]
float64 work                # W [J]

float64 energy_right        # [J]
float64 energy_left         # [J]
float64 energy_expenditure  # E_exp [J]
float64 efficiency          # eta [%]
float64 cost_per_distance   # E_m [J/(kg m)]

float64 latency_state_p50   # [s]
float64 latency_state_p99   # [s]
float64 latency_command_p50 # [s]
float64 latency_command_p99 # [s]
float64 round_trip_p50      # [s]
float64 round_trip_p99      # [s]
float64 slack_min           # [s]
uint32 deadline_misses      # [-]

bool converged
