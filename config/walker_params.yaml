# The walker's physical parameters (paper Appendices A and B) in the standard ROS 2
# parameter-file form. These are the defaults of walker_sim.core.walker_params.WalkerParams
# (tests/test_config.py checks that they agree); units and ranges are in that dataclass.
walker_sim:
  ros__parameters:
    hip_mass: 1.0            # m_h [kg]
    foot_mass: 0.04          # m_f [kg]
    leg_length: 1.0          # l_leg [m]
    gravity: 9.81            # g [m/s^2]
    ground_stiffness: 1.0e+5 # K_y [N/m]
    ground_damping_y: 1.0e+4 # B_y [N s/m], acts while the foot moves down
    ground_damping_x: 1.0e+6 # B_x [N s/m]
    omega_ground: 0.1        # omega_G [rad/s], stance threshold
    slope: 2.6e-3            # alpha [rad], positive downhill
    hip_stiffness: 0.0       # K_h [N m/rad]
