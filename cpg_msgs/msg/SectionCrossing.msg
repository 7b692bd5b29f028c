# The walker crossing its Poincare section theta_r - theta_l = 0, located exactly by the
# integrator (not sampled). Strides run from one upward crossing to the next; the monitor
# computes each stride's metrics from two crossings (walker_sim.core.gait_metrics).
#
# Fields:
#   header        stamp = sim time of the crossing (between two control samples), rounded to
#                 the nanosecond; frame_id unused
#   time          the same sim time as a double, unrounded (what the metrics use) [s]
#   direction     +1: the right leg passes the left going forward (a stride boundary);
#                 -1: the left leg passes the right (the half-stride) [-]
#   loop_closed   false during the open-loop warm start (those crossings start no stride)
#   x_hip         hip position along the ground [m]
#   work_right/left     cumulative work of that hip since t = 0, int tau_j omega_j dt [J]
#   energy_right/left   cumulative expenditure of that hip since t = 0, int |M_j omega_j| dt [J]

std_msgs/Header header
float64 time                # [s]

int8 direction              # +1 | -1
bool loop_closed

float64 x_hip               # [m]
float64 work_right          # [J]
float64 work_left           # [J]
float64 energy_right        # [J]
float64 energy_left         # [J]

# The loop's measured latencies over the control periods since the previous crossing, for
# the per-stride summary (the monitor's p50/p99 and slack), so that no reader needs the
# 1 kHz /walker/state for them. One entry per period (its sample published after the
# previous crossing, up to this one), right and left leg interleaved; empty before the
# loop closes and when passive; NaN where not measured (a held command). The same values
# as the *_latency_* and round_trip_* fields of /walker/state.
#   state_latency      sample published by the walker -> received by the CPG [s]
#   command_latency    command published by the CPG -> received by the walker [s]
#   round_trip         sample published -> its command received [s]
#   deadline_misses    cumulative count of periods that held a previous command, as in
#                      /walker/state at the crossing [-]
float64[] state_latency     # [s]
float64[] command_latency   # [s]
float64[] round_trip        # [s]
uint32 deadline_misses      # [-] cumulative
