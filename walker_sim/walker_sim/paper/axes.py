"""Axis helpers the paper's figures share (matplotlib: :func:`walker_sim.plots.pyplot`)."""


def no_offset(ax) -> None:
    """Plain tick labels on y: no offset, no scientific multiplier."""
    ax.ticklabel_format(axis='y', useOffset=False, style='plain')


def slope_axis(ax, label: bool = True) -> None:
    """An x axis of slopes in 10^-3 rad (the figures plot slope * 1e3), with a grid."""
    if label:
        ax.set_xlabel(r'slope $\alpha$ [$10^{-3}$ rad]')
    ax.grid(True, alpha=0.3)
