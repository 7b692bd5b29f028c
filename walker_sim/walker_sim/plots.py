"""Figures of a simulated or recorded walk (matplotlib, Agg backend; no display needed),
drawn by the CLI and the bag tools; :func:`pyplot` is also what the paper's figures
(:mod:`walker_sim.paper`) draw with.

Conventions every figure here keeps, so that a reader is not misled:

* every axis is labelled with its quantity and unit; twin axes share one legend;
* legends sit above their panel, outside the data, so they never cover a curve;
* tick labels never use an offset, and a series that is constant to 1e-6 relative is
  drawn flat in a window of +-0.1 % around its value (and says so), so integrator noise
  of 1e-10 does not turn into a zigzag across the whole panel;
* the title says what was run (the parameters).
"""

import math
import shutil

import numpy as np

from walker_sim.core import walker_model as wm

#: a series whose span is below this relative to its magnitude is drawn as constant
FLAT_RELATIVE = 1e-6

RIGHT, LEFT = 'C3', 'C0'        # leg colours, as the Foxglove markers draw them


def pyplot():
    """matplotlib.pyplot on the Agg backend (files only, no display), imported on first
    use (matplotlib is slow to import and most commands draw nothing)."""
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def writable_formats():
    """File name extensions matplotlib can write here, sorted (pgf only when its TeX
    system is installed: it needs one to measure text)."""
    import matplotlib
    from matplotlib.backend_bases import FigureCanvasBase
    formats = set(FigureCanvasBase.get_supported_filetypes())
    if not shutil.which(matplotlib.rcParams['pgf.texsystem']):
        formats.discard('pgf')
    return sorted(formats)


def _legend(ax, handles=None, ncol=None):
    """One legend above the panel (outside the data), for ax and its twins."""
    if handles is None:
        handles = [h for a in [ax] + list(getattr(ax, '_cpgwalk_twins', []))
                   for h in a.get_legend_handles_labels()[0]]
    if not handles:
        return
    ax.legend(handles=handles, loc='lower left', bbox_to_anchor=(0.0, 1.0),
              ncol=ncol or len(handles), frameon=False, fontsize=8, borderaxespad=0.2,
              handlelength=1.5, columnspacing=1.0)


def _twin(ax):
    a2 = ax.twinx()
    ax._cpgwalk_twins = getattr(ax, '_cpgwalk_twins', []) + [a2]
    return a2


def _plain_y(ax, values, name='', unit='', slot=0):
    """No offset in the tick labels; a series constant to FLAT_RELATIVE drawn flat, with a
    note (slot: its row, so that a twin axis' note does not overwrite this one's)."""
    ax.ticklabel_format(axis='y', useOffset=False, style='plain')
    v = np.asarray([x for x in values if x is not None and math.isfinite(x)], float)
    if not len(v):
        return
    lo, hi = float(v.min()), float(v.max())
    mid = 0.5 * (lo + hi)
    if hi - lo <= FLAT_RELATIVE * abs(mid) and mid != 0.0:
        half = 1e-3 * abs(mid)
        ax.set_ylim(mid - half, mid + half)
        ax.text(0.98, 0.04 + 0.07 * slot, '%s constant to %.0e relative: %.6g%s' % (
            name, FLAT_RELATIVE, mid, (' ' + unit) if unit else ''), transform=ax.transAxes,
            ha='right', va='bottom', fontsize=7, color='0.35')


#: x axis of the per-stride panels: the stride's index, or the sim time at its end
STRIDE_X = {'index': 'stride (index)', 'time': 'sim time at the end of the stride [s]'}


def _stride_x(strides, against):
    if against not in STRIDE_X:
        raise ValueError('against = %r: allowed %s' % (against, ', '.join(STRIDE_X)))
    return [s.index if against == 'index' else s.t_end for s in strides]


def _stride_axes(ax, xlabel='stride (index)', integer=True):
    from matplotlib.ticker import MaxNLocator
    ax.set_xlabel(xlabel)
    if integer:
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.grid(True, alpha=0.3)


def _series(ax, idx, values, style, color, label, unit='', slot=0):
    h, = ax.plot(idx, values, style, ms=3, color=color, label=label)
    _plain_y(ax, values, label.split(',')[0].split(' ')[0], unit, slot)
    return h


def plot_passive(path, times, samples, strides, title='', last_seconds=None):
    """Leg angles and velocities over the last seconds of a passive walk (both legs), and
    S, v, T per stride, into one figure (format from the extension)."""
    plt = pyplot()
    fig, axes = plt.subplots(2, 2, figsize=(12, 7.5), constrained_layout=True)
    t = np.asarray(times)
    y = np.asarray(samples)
    span = ''
    if last_seconds is not None and len(t) and t[-1] - t[0] > last_seconds:
        keep = t >= t[-1] - last_seconds
        t, y = t[keep], y[keep]
        span = ' (the last %g s of the walk)' % last_seconds
    for ax, (i_r, i_l), ylab in ((axes[0, 0], (wm.TH_R, wm.TH_L), 'leg angle theta [rad]'),
                                 (axes[1, 0], (wm.OM_R, wm.OM_L),
                                  'leg angular velocity omega [rad/s]')):
        if len(t):
            ax.plot(t, y[:, i_r], color=RIGHT, lw=1.0, label='right leg')
            ax.plot(t, y[:, i_l], color=LEFT, lw=1.0, label='left leg')
        ax.axhline(0.0, color='0.7', lw=0.6)
        ax.set_ylabel(ylab)
        ax.set_xlabel('sim time t [s]%s' % span)
        ax.grid(True, alpha=0.3)
        _legend(ax)
    idx = [s.index for s in strides]
    ax = axes[0, 1]
    _series(ax, idx, [s.S for s in strides], 'o-', 'C0', 'S, stride length [m]', 'm')
    ax.set_ylabel('S [m]')
    a2 = _twin(ax)
    _series(a2, idx, [s.v for s in strides], 's--', 'C1', 'v, speed [m/s] (right axis)',
            'm/s', slot=1)
    a2.set_ylabel('v [m/s]')
    _stride_axes(ax)
    _legend(ax)
    ax = axes[1, 1]
    _series(ax, idx, [s.T for s in strides], 'o-', 'C2', 'T, stride period [s]', 's')
    ax.set_ylabel('T [s]')
    _stride_axes(ax)
    _legend(ax)
    if title:
        fig.suptitle(title)
    fig.savefig(path, dpi=100)
    plt.close(fig)


def _cycle_panels(axes, cycle, hold, label):
    """theta, omega, M of both legs over one stride (the paper's Fig. 6). A held M is
    drawn at the middle of the period it was held over (a staircase of 1 ms steps only
    looks like noise at this scale)."""
    t = np.asarray(cycle.get('t', []))
    h = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    t_m = t + {'pre': -0.5 * h, 'post': 0.5 * h}.get(hold, 0.0)
    for ax, key, ylab in ((axes[0], 'theta', 'leg angle theta [rad]'),
                          (axes[1], 'omega', 'leg angular velocity omega [rad/s]'),
                          (axes[2], 'M', 'hip moment M [N m] (Eq. C.8, extensor +)')):
        if len(t):
            tt = t_m if key == 'M' else t
            ax.plot(tt, cycle[key + '_r'], color=RIGHT, lw=1.2, label='right leg')
            ax.plot(tt, cycle[key + '_l'], color=LEFT, lw=1.2, label='left leg')
        else:
            ax.text(0.5, 0.5, 'no samples of this stride', transform=ax.transAxes,
                    ha='center')
        ax.axhline(0.0, color='0.7', lw=0.6)
        ax.ticklabel_format(axis='y', useOffset=False)
        ax.set_xlabel('time since the stride began [s]; %s' % label, fontsize=8)
        ax.set_ylabel(ylab)
        ax.grid(True, alpha=0.3)
        _legend(ax)


def _metric_panels(axes, strides, against='index', mark=None):
    """Per stride: S and v; T; eta and E_m (twin axes with one legend each), against the
    stride index or the sim time at the stride's end (``against``: 'index', 'time');
    ``mark``: an x drawn as a dotted line (the stride shown above)."""
    idx = _stride_x(strides, against)
    ax = axes[0]
    _series(ax, idx, [s.S for s in strides], 'o-', 'C0', 'S, stride length [m]', 'm')
    ax.set_ylabel('S [m]')
    a2 = _twin(ax)
    _series(a2, idx, [s.v for s in strides], 's--', 'C1', 'v, speed [m/s] (right axis)',
            'm/s', slot=1)
    a2.set_ylabel('v [m/s]')
    ax = axes[1]
    _series(ax, idx, [s.T for s in strides], 'o-', 'C2', 'T, stride period [s]', 's')
    ax.set_ylabel('T [s]')
    ax = axes[2]
    _series(ax, idx, [s.eta for s in strides], 'o-', 'C4', 'eta, efficiency [%] (Eq. 1)',
            '%')
    ax.set_ylabel('eta [%]')
    a2 = _twin(ax)
    _series(a2, idx, [s.E_m for s in strides], 's--', 'C5',
            'E_m [J/(kg m)] (Eq. 3, right axis)', 'J/(kg m)', slot=1)
    a2.set_ylabel('E_m [J/(kg m)]')
    for ax in axes:
        _stride_axes(ax, STRIDE_X[against], integer=against == 'index')
        if mark is not None:
            ax.axvline(mark, color='0.5', ls=':', lw=0.9)
        _legend(ax, ncol=1)
        if not strides:
            ax.text(0.5, 0.5, 'no complete stride', transform=ax.transAxes, ha='center')


LATENCY_KEYS = (('state_p50', 'sample->CPG p50'), ('state_p99', 'sample->CPG p99'),
                ('command_p50', 'CPG->walker p50'), ('command_p99', 'CPG->walker p99'),
                ('round_trip_p99', 'round trip p99'))


def _latency_panel(ax, latencies, tau_c, note='', against='index'):
    """Per-stride latency percentiles [ms] (log scale) against the budget tau_c; the x of
    each stride in ``latencies`` is its index or its end time (``against``)."""
    from matplotlib.ticker import FuncFormatter, NullFormatter
    values = []
    for key, lab in LATENCY_KEYS:
        pts = [(i, 1e3 * d[key]) for i, d in latencies
               if d.get(key) is not None and math.isfinite(d[key]) and d[key] > 0.0]
        if pts:
            ax.plot(*zip(*pts), '.-', label=lab)
            values += [v for _, v in pts]
    drawn = bool(values)
    if tau_c:
        ax.axhline(1e3 * tau_c, color='0.4', ls='--', lw=0.9,
                   label='tau_c = %g ms (the budget)' % (1e3 * tau_c))
        values.append(1e3 * tau_c)
    if values:
        ax.set_yscale('log')
        plain = FuncFormatter(lambda v, _: '%g' % v)
        ax.yaxis.set_major_formatter(plain)
        # within one decade only minor ticks carry numbers: label them too
        ax.yaxis.set_minor_formatter(plain if max(values) < 10 * min(values)
                                     else NullFormatter())
    if not drawn:
        ax.text(0.5, 0.5, 'no latency measured in these strides', transform=ax.transAxes,
                ha='center')
    ax.set_ylabel('latency [ms]')
    _stride_axes(ax, STRIDE_X[against] + ('\n(%s)' % note if note else ''),
                 integer=against == 'index')
    _legend(ax)


def plot_stride_and_metrics(path, cycle, strides, title, cycle_label='', hold=None,
                            latencies=None, tau_c=None, latency_note='', dpi=90,
                            against='index', mark=None):
    """The paper's Fig. 6 for one stride (theta, omega and M of both legs over one gait
    cycle) above the per-stride S, v, T, eta and E_m; with ``latencies`` (from a bag: a
    list of (stride index, {state_p50, ...} in s)) a row of latencies against tau_c.

    :param cycle: arrays ``t`` (time since the stride began [s]), ``theta_r``,
        ``theta_l``, ``omega_r``, ``omega_l``, ``M_r``, ``M_l``.
    :param against: the per-stride panels' x: 'index' or 'time' (sim time at the
        stride's end [s]; the ``latencies`` then carry that time as their x), ``mark`` an
        x to mark (the stride drawn above).
    :param hold: how M is held between samples: 'post' (the sample's M holds until the
        next sample, as the offline loop traces it), 'pre' (the sample carries the M of
        the period that ended at it, as /joint_states does) or None (continuous).
    """
    plt = pyplot()
    rows = 3 if latencies is not None else 2
    fig = plt.figure(figsize=(15, 4.0 * rows + 0.6), constrained_layout=True)
    grid = fig.add_gridspec(rows, 3)
    top = [fig.add_subplot(grid[0, i]) for i in range(3)]
    mid = [fig.add_subplot(grid[1, i]) for i in range(3)]
    _cycle_panels(top, cycle, hold, cycle_label)
    _metric_panels(mid, strides, against, mark)
    if latencies is not None:
        _latency_panel(fig.add_subplot(grid[2, :]), latencies, tau_c, latency_note, against)
    fig.suptitle(title)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def plot_closed_loop(path, res, title=''):
    """Fig. 6 for the last stride of a closed-loop run and its per-stride metrics.
    ``res`` is a ``closed_loop.LoopResult`` with a trace."""
    tr = res.trace or {}
    t = np.asarray(tr.get('t', []))
    if res.strides and len(t):
        last = res.strides[-1]
        keep = (t >= last.t_start) & (t <= last.t_end)
        label = 'the last stride, %d (t = %.3f to %.3f s)' % (last.index, last.t_start,
                                                               last.t_end)
        t0 = last.t_start
    else:
        keep = t >= (t[-1] - 1.0 if len(t) else 0.0)
        label = 'the last second (no complete stride)'
        t0 = t[keep][0] if keep.any() else 0.0
    cycle = {'t': t[keep] - t0}
    for key in ('theta', 'omega', 'M'):
        for leg in ('r', 'l'):
            cycle['%s_%s' % (key, leg)] = np.asarray(tr.get('%s_%s' % (key, leg), []))[keep]
    hold = 'post' if res.config.coupling == 'sampled' else None
    plot_stride_and_metrics(path, cycle, res.strides,
                            title + ('' if res.walks else '\nstopped: %s' % res.reason),
                            cycle_label=label, hold=hold)
