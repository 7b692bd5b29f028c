"""/walker/state (cpg_msgs/WalkerState) of one period, filled in place (ROS layer:
walker_sim's message building, apart from the node)."""

from cpgwalk_common.stamps import set_stamp


def fill(ws, energy, walker, commands, applied, closed, loop_closed, k, t_ns, y):
    """Fill the WalkerState ``ws`` for period k (t_ns) and state y: the hip and legs, the
    feet and stance flags, the energies (into the scratch array ``energy``), the moments
    the safety layer ``applied`` (zero while the loop is open, ``closed`` False), the
    commands' steps and latencies (``commands``: the command buffer); returns ws."""
    set_stamp(ws.header.stamp, t_ns)
    ws.step = k
    # one conversion of the state to Python floats (cheaper than indexing numpy 20 times)
    (x_h, y_h, th_r, th_l, vx, vy, om_r, om_l, w_g, w_r, w_l, e_r, e_l) = y.tolist()
    ws.x_hip, ws.y_hip, ws.vx_hip, ws.vy_hip = x_h, y_h, vx, vy
    ws.theta_right, ws.theta_left, ws.omega_right, ws.omega_left = th_r, th_l, om_r, om_l
    (ws.foot_x_right, ws.foot_y_right, ws.foot_x_left,
     ws.foot_y_left) = walker.model.feet(y).tolist()           # Eq. B.2
    ws.stance_right, ws.stance_left = walker.model.stance_flags(walker.integ.s)
    e = walker.model.energy_into(y, walker.p, energy)
    ws.kinetic_energy = float(e[0])
    ws.potential_energy = float(e[1] + e[2])
    ws.ground_dissipated = -w_g
    ws.hip_work_right, ws.hip_work_left = w_r, w_l
    ws.energy_right, ws.energy_left = e_r, e_l
    ws.loop_closed = loop_closed
    r, lft = commands.applied['right'], commands.applied['left']
    ws.moment_right, ws.moment_left = ((applied['right'], applied['left']) if closed
                                       else (0.0, 0.0))
    ws.command_step_right, ws.command_step_left = r.step, lft.step
    ws.state_latency_right, ws.command_latency_right, ws.round_trip_right = (
        r.latency.state, r.latency.command, r.latency.round_trip)
    ws.state_latency_left, ws.command_latency_left, ws.round_trip_left = (
        lft.latency.state, lft.latency.command, lft.latency.round_trip)
    ws.deadline_misses = commands.misses
    return ws
