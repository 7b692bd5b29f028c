"""Figures of a simulated walk (matplotlib, Agg backend; no display needed)."""

import numpy as np

from walker_sim.core import walker_model as wm


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def plot_passive(path, times, samples, strides, title='', last_seconds=None):
    """Leg angles and velocities over time, and S, T, v per stride, into a PNG."""
    plt = _pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(12, 7), constrained_layout=True)
    t = np.asarray(times)
    y = np.asarray(samples)
    if last_seconds is not None and len(t):
        keep = t >= t[-1] - last_seconds
        t, y = t[keep], y[keep]
    ax = axes[0, 0]
    if len(t):
        ax.plot(t, y[:, wm.TH_R], label='theta_r')
        ax.plot(t, y[:, wm.TH_L], label='theta_l')
    ax.set_ylabel('leg angle [rad]')
    ax.set_xlabel('t [s]')
    ax.legend(loc='upper right')
    ax.grid(True, alpha=0.3)
    ax = axes[1, 0]
    if len(t):
        ax.plot(t, y[:, wm.OM_R], label='omega_r')
        ax.plot(t, y[:, wm.OM_L], label='omega_l')
    ax.set_ylabel('leg angular velocity [rad/s]')
    ax.set_xlabel('t [s]')
    ax.legend(loc='upper right')
    ax.grid(True, alpha=0.3)
    idx = [s.index for s in strides]
    ax = axes[0, 1]
    ax.plot(idx, [s.S for s in strides], 'o-', label='S [m]')
    ax.plot(idx, [s.v for s in strides], 's-', label='v [m/s]')
    ax.set_xlabel('stride')
    ax.legend()
    ax.grid(True, alpha=0.3)
    ax = axes[1, 1]
    ax.plot(idx, [s.T for s in strides], 'o-', color='C2', label='T [s]')
    ax.set_xlabel('stride')
    ax.set_ylabel('stride period T [s]')
    ax.legend()
    ax.grid(True, alpha=0.3)
    if title:
        fig.suptitle(title)
    fig.savefig(path, dpi=100)
    plt.close(fig)
