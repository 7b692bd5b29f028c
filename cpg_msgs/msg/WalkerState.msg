# Base state of the walker at one control sample, for the monitor, bags and plots.
# The leg angles and velocities also go out on /joint_states; this message adds what a
# JointState cannot carry (hip position, feet, contact flags, energy bookkeeping).
#
# Fields (frame: x along the ground, y perpendicular to it, both in the plane of motion):
#   header             stamp = sim time of the sample, t_k = k * h; frame_id unused
#   step               control-period index k of the sample [-]
#   x_hip, y_hip       hip position parallel / perpendicular to the ground [m]
#   vx_hip, vy_hip     hip velocity parallel / perpendicular to the ground [m/s]
#   theta_right/left   leg angle from the ground perpendicular (the fixed virtual torso) [rad]
#   omega_right/left   leg angular velocity [rad/s]
#   foot_x_*, foot_y_* foot position parallel / perpendicular to the ground [m]
#   stance_right/left  true while that foot is in ground contact [-]
#   kinetic_energy     kinetic energy of the whole walker [J]
#   potential_energy   potential energy: gravity plus the hip springs [J]
#   ground_dissipated  cumulative energy taken out by the ground contact since t = 0 [J]
#   hip_work_right/left cumulative work done by each hip moment since t = 0 [J]
#   moment_right/left  hip moment applied over the period [t_k, t_k + h) [N m]

std_msgs/Header header

uint64 step                 # k [-]

float64 x_hip               # [m]
float64 y_hip               # [m]
float64 vx_hip              # [m/s]
float64 vy_hip              # [m/s]

float64 theta_right         # [rad]
float64 theta_left          # [rad]
float64 omega_right         # [rad/s]
float64 omega_left          # [rad/s]

float64 foot_x_right        # [m]
float64 foot_y_right        # [m]
float64 foot_x_left         # [m]
float64 foot_y_left         # [m]

bool stance_right
bool stance_left

float64 kinetic_energy      # [J]
float64 potential_energy    # [J] gravity + hip springs
float64 ground_dissipated   # [J] cumulative
float64 hip_work_right      # [J] cumulative
float64 hip_work_left       # [J] cumulative

float64 moment_right        # [N m] over [t_k, t_k + h)
float64 moment_left         # [N m] over [t_k, t_k + h)
