# A disturbance walker_sim applied, published on /walker_sim/disturbance (latched,
# reliable: recorded in bags), one message at the control period it took effect.
#
# Fields:
#   header        stamp = sim time of the period it took effect at, t_k = k h
#   time          the same sim time as a double [s]
#   period        the control period k it took effect at [-]
#   stride        the stride it belongs to (counted from the first after the loop closed) [-]
#   kind          step: a floor step; push: a push starts; rough: a rough-ground footfall
#   magnitude     step and rough: the floor-height difference of that footfall [m];
#                 push: the force F [N] (negative backwards)
#   duration      push: how long it acts [s] (a whole number of control periods); else 0
#   floor_right   the right foot's floor level from this period on [m]
#   floor_left    the left foot's floor level from this period on [m]

std_msgs/Header header
float64 time            # [s]
int64 period            # [-]
int64 stride            # [-]
string kind             # step | push | rough
float64 magnitude       # [m] or [N]
float64 duration        # [s]
float64 floor_right     # [m]
float64 floor_left      # [m]
