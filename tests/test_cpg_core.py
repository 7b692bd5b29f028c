"""The CPG core of Appendix C: parameters, the feedback rules, the endogenous frequency."""

import json
import math

import numpy as np
import pytest

from cpg_controller.core import cpg_core
from cpg_controller.core.cpg_params import CpgParams


def test_feedback_gains_follow_g_p_by_the_papers_rules():
    p = CpgParams(g_p=19.0)
    assert p.g_d_effective == pytest.approx(0.08 * 19.0)
    assert p.g_i_effective == pytest.approx(2 * math.pi * 0.62 * 19.0)
    q = CpgParams(g_p=19.0, tau_c=0.1, g_d_follows_delay=True)
    assert q.g_d_effective == pytest.approx(0.08 * 19.0 * 2.0)
    r = CpgParams(g_p=19.0, g_d=0.0, g_i=0.0)
    assert r.g_d_effective == 0.0 and r.g_i_effective == 0.0
    assert p.k_ef == pytest.approx(0.004)


def test_bad_cpg_parameters_are_refused():
    with pytest.raises(ValueError, match='g_p = -1.0 is out of range'):
        CpgParams(g_p=-1.0)
    with pytest.raises(ValueError, match='u0 = inf is not finite'):
        CpgParams(u0=math.inf)


def test_endogenous_frequency_is_062_and_independent_of_u0():
    fs = [cpg_core.endogenous_frequency(CpgParams(u0=u0), measure=20.0)
          for u0 in (0.12, 1.0, 8.19)]
    assert all(abs(f - 0.62) < 0.01 for f in fs), fs
    assert max(fs) - min(fs) < 1e-6


def test_extensor_fires_for_a_forward_leg_and_gives_a_positive_moment():
    # held feedback of a leg forward (theta > 0): the extensor wins, M = k_eE y_E > 0
    p = CpgParams(g_p=2.0)
    x = np.zeros(5)
    for _ in range(3000):
        x = cpg_core.rk4_step(x, 0.2, cpg_core.feedback(0.2, 0.0, 0.0, p), 1e-3, p)
    y_f, y_e = cpg_core.outputs(x)
    assert y_e > 0.0 and y_f == 0.0
    assert cpg_core.hip_moment(x, p) == pytest.approx(p.k_ee * y_e)


def test_cpg_frequency_command(cpgwalk):
    r = cpgwalk('cpg-frequency', '--json')
    assert r.returncode == 0, r.stderr
    assert abs(json.loads(r.stdout)['f_cpg'] - 0.62) < 0.01
