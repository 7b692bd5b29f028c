"""The per-stride panels: against the stride index or the sim time (bag plot)."""

from types import SimpleNamespace

import numpy as np
import pytest

from walker_sim import plots


def _strides(n=4):
    return [SimpleNamespace(index=i, t_start=0.5 * i, t_end=0.5 * (i + 1), S=0.26 + 1e-3 * i,
                            v=0.52, T=0.5, eta=99.9, E_m=0.024) for i in range(n)]


def _cycle():
    t = np.linspace(0.0, 0.5, 51)
    return {'t': t, **{k: np.sin(t) for k in ('theta_r', 'theta_l', 'omega_r', 'omega_l',
                                                 'M_r', 'M_l')}}


def test_stride_x_is_the_index_or_the_end_time():
    s = _strides()
    assert plots._stride_x(s, 'index') == [0, 1, 2, 3]
    assert plots._stride_x(s, 'time') == [0.5, 1.0, 1.5, 2.0]
    with pytest.raises(ValueError, match="allowed index, time"):
        plots._stride_x(s, 'stride')


def test_strides_over_time_with_latencies_writes_a_png(tmp_path):
    s = _strides()
    lat = [(x.t_end, {'state_p50': 1e-3, 'state_p99': 2e-3, 'command_p50': 3e-3,
                      'command_p99': 4e-3, 'round_trip_p99': 6e-3}) for x in s]
    out = tmp_path / 'p.png'
    plots.plot_stride_and_metrics(str(out), _cycle(), s, 'test', latencies=lat, tau_c=0.05,
                                  against='time', mark=s[2].t_end)
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
