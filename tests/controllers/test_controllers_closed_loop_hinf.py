"""SMC + H-infinity in closed loop with the plant FMU against a solve_ivp reference.

The reference is the continuous-time closed loop written here from the paper: plant
(smooth contact), eq. 15 with sat(s/phi), d(zeta)/dt = u_inf, and u_inf = -g2' P q
(state feedback) or u_inf = -g2' P xi with the filter of eq. 37 (output feedback,
xi(0) = 0).  Only P and Z come from the design.  The sampled loop must converge to it
at first order in the sample period h (error ratio 0.4-0.6 when h halves), with
max |q6 - q6_ref| <= 10 h: over 0-10 s by default (the transient, where the largest
errors are: the same maxima of q6's error as over 0-25 s, measured 3.9e-3 and 4.1e-3 m
at h = 1e-3 s), over the figures' 0-25 s in the slow suite (``-m slow``).
"""

from __future__ import annotations

import math
import pathlib
import re

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import cosim
from controllers.hinf_design import design

SCENARIOS = pathlib.Path(__file__).resolve().parents[2] / "scenarios"
M1, M2, S01, S02, S11, S12, FC1, FC2 = 1.06238, 1.111, 7.695, 2.1141, 1.0, 1.0, 1.0, 1.0
A, B, C, K, XD2 = 0.14647, 0.05151, 0.0126, 375.42, 0.2269
XD1 = XD2 - A - B - C / 2
GAMMA, PHI = 1.6, 0.01


def f_smooth(d):
    return K * (d - C * math.tanh(d / C))


def reference(feedback: str, stop: float = 25.0):
    d = design()
    P, Z = np.array(d.P), np.array(d.Z)
    g1 = np.zeros((8, 6))
    g1[2, 0], g1[3, 2], g1[6, 1], g1[7, 3] = 1 / M1, 1, 1 / M2, 1
    g2 = np.zeros((8, 1))
    g2[2, 0] = 1.0
    C2 = np.zeros((2, 8))
    C2[0, 1] = C2[1, 5] = 1.0
    G = (g1 @ g1.T / GAMMA**2 - g2 @ g2.T) @ P
    L = Z @ C2.T
    gain = (g2.T @ P)[0]

    def rhs(t, z):
        x1, x2, v1, v2, F1, F2, q1, q5, zeta = z[:9]
        q2, q6 = x1 - XD1, x2 - XD2
        if feedback == "state":
            u_inf = -gain @ np.array([q1, q2, v1, F1, q5, q6, v2, F2])
            dxi = []
        else:
            xi = z[9:]
            u_inf = -gain @ xi
            e1, e2, e3, e4, e5, e6, e7, e8 = xi
            eta = -C * math.tanh((e2 - e6) / C)
            f1 = np.array([e2, e3, -e3 - e6 - e7, S11 * e3, e6, e7,
                           -S02 / M2 * e7 - e8 / M2 + K / M2 * (e2 - e6) + K * eta / M2,
                           S12 * e7])
            f2 = np.array([0, 0, 0, -S11 * abs(e3) * e4 / FC1, 0, 0, 0, -S12 * abs(e7) * e8 / FC2])
            dxi = list(f1 + f2 + G @ xi + L @ np.array([q2 - e2, q6 - e6]))
        delta = x1 + A - x2 + B + C / 2
        s = q2 + v1 + q5 + q6 - zeta
        u = S01 * v1 + F1 + f_smooth(delta) + M1 * (-v1 - q6 - v2 + u_inf - 2.0 * s
                                                     - min(1.0, max(-1.0, s / PHI)))
        f = f_smooth(delta)
        return [v1, v2, (u - S01 * v1 - F1 - f) / M1, (-S02 * v2 - F2 + f) / M2,
                S11 * v1 - S11 * abs(v1) * F1 / FC1, S12 * v2 - S12 * abs(v2) * F2 / FC2,
                q2, q6, u_inf] + dxi

    z0 = [XD1 - 0.015, XD2 - 0.005, 0, 0, 0, 0, 0, 0, 0.98] + ([0.0] * 8 * (feedback == "output"))
    sol = solve_ivp(rhs, (0.0, stop), z0, method="DOP853", rtol=1e-10, atol=1e-12,
                    max_step=0.01, dense_output=True)
    assert sol.success
    return sol


def sampled(feedback: str, h: float, stop: float = 25.0):
    over = {"simulation.step": h, "components.ctrl.sample_period": h, "simulation.stop": stop,
            "recording.every": max(1, round(1e-3 / h)),
            "components.ctrl.parameters.switching": "sat",
            "components.ctrl.parameters.phi": PHI}
    if feedback == "state":
        path = SCENARIOS / "rascon2012_fig5.toml"
        over["components.ctrl.class"] = "controllers.smc_hinf:SMCHinfController"
    else:
        path = SCENARIOS / "rascon2012_fig4.toml"
    over["components.ctrl.parameters.feedback"] = feedback
    return cosim.load_scenario(path, overrides=over).run().data


def _converges(feedback: str, stop: float) -> None:
    ref = reference(feedback, stop)
    err_q6, err_zeta = {}, {}
    for h in (1e-3, 5e-4):
        d = sampled(feedback, h, stop)
        assert d["time"][-1] == pytest.approx(stop)
        z = ref.sol(d["time"])
        err_q6[h] = np.abs(d["ctrl.q6"] - (z[1] - XD2)).max()
        err_zeta[h] = np.abs(d["ctrl.zeta"] - z[8]).max()
        assert np.abs(z[1] - XD2).max() > 0.25           # a real transient
    assert err_q6[1e-3] <= 10 * 1e-3
    assert 0.4 < err_q6[5e-4] / err_q6[1e-3] < 0.6
    assert 0.4 < err_zeta[5e-4] / err_zeta[1e-3] < 0.6


@pytest.mark.parametrize("feedback", ["state", "output"])
def test_smc_hinf_converges_to_the_continuous_loop(feedback):
    _converges(feedback, stop=10.0)


@pytest.mark.slow  # the figures' 25 s: 10 s of CPU for the two loops, against 3 s
@pytest.mark.parametrize("feedback", ["state", "output"])
def test_smc_hinf_converges_over_the_figures_25_s(feedback):
    _converges(feedback, stop=25.0)


# -- the output-feedback loop is not stable: docs/rascon2012.md, ambiguity 6 ----------

DOCS = pathlib.Path(__file__).resolve().parents[2] / "docs"
_DRIFT = re.compile(r"Fig\. 4 run for 200 s \(`--set simulation.stop=200`\) drifts away, q6 = "
                    r"(-?[\d.]+) mm at 25 s, ([\d.]+) mm at 50 s, ([\d.]+) mm at 100 s, "
                    r"([\d.]+) m at 200 s")


def _stated_drift() -> list[float]:
    """q6 at 25, 50, 100, 200 s [m] as docs/rascon2012.md states it."""
    found = _DRIFT.search(" ".join((DOCS / "rascon2012.md").read_text().split()))
    assert found, "docs/rascon2012.md no longer states the Fig. 4 drift"
    values = [float(v) for v in found.groups()]
    return [v * 1e-3 for v in values[:3]] + [values[3]]


def _fig4(stop: float) -> tuple[np.ndarray, np.ndarray]:
    """Time and q6 of the Fig. 4 scenario run to ``stop``."""
    r = cosim.load_scenario(SCENARIOS / "rascon2012_fig4.toml",
                            overrides={"simulation.stop": stop}).run(plots=False)
    return r.time, r["ctrl.q6"]


def _q6_at(stop: float, times) -> np.ndarray:
    return np.interp(times, *_fig4(stop))


def test_fig4_drifts_away_after_the_figures_25_s():
    """The run of Fig. 4 (output feedback, h = 1e-3 s) carried on to 100 s: q6 leaves
    the 1 cm band the study's 25 s runs see (0.4 s of CPU in the compiled loop)."""
    stated = _stated_drift()
    t, q = _fig4(100.0)
    q6 = np.interp([25.0, 50.0, 100.0], t, q)
    np.testing.assert_allclose(q6, stated[:3], rtol=0.06)      # the digits stated
    assert abs(q6[0]) < 0.01 < abs(q6[2])                        # inside 1 cm at 25 s only
    # docs/study.md: "-7.7 mm at 20 s, -4.4 mm at 25 s, zero at 32.9 s"
    text = " ".join((DOCS / "study.md").read_text().split())
    assert "(Fig. 4's run: -7.7 mm at 20 s, -4.4 mm at 25 s, zero at 32.9 s)" in text
    late = t > 10.0
    crossing = t[late][np.flatnonzero(np.diff(np.sign(q[late])))]
    assert len(crossing) == 1 and abs(crossing[0] - 32.9) < 0.05
    assert abs(np.interp(20.0, t, q) - -7.7e-3) < 0.05e-3


def test_the_study_page_states_the_same_drift():
    """docs/study.md explains hinf_rk4's 7.3-7.7 mm 'plateau' by this drift (no 'offset')."""
    text = " ".join((DOCS / "study.md").read_text().split())
    found = re.search(r"run for 200 s, Fig\. 4's q6 is (-?[\d.]+) mm at 25 s, ([\d.]+) mm at "
                      r"50 s, ([\d.]+) mm at 100 s and ([\d.]+) m at 200 s", text)
    assert found, "docs/study.md no longer states the Fig. 4 drift"
    values = [float(v) for v in found.groups()]
    assert [v * 1e-3 for v in values[:3]] + [values[3]] == _stated_drift()
    assert "slow offset" not in text


@pytest.mark.slow   # a 200 s run and a 100 s solve_ivp of the 17-state loop
def test_fig4_drift_is_the_continuous_loops_too():
    """The continuous-time loop (the reference above, output feedback, sat switching)
    drifts the same way: the instability is the controller's, not the sampling's."""
    stated = _stated_drift()
    q6 = _q6_at(200.0, [25.0, 50.0, 100.0, 200.0])
    np.testing.assert_allclose(q6, stated, rtol=0.06)
    ref = reference("output", stop=100.0)
    q6_ref = ref.sol(np.array([25.0, 50.0, 100.0]))[1] - XD2
    assert abs(q6_ref[2]) > 0.01 and np.sign(q6_ref[2]) == np.sign(q6[2])
    assert abs(q6_ref[2]) > 3 * abs(q6_ref[1])                   # growing, not settling
