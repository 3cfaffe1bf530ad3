"""Open-loop accuracy of TwoMassContact against the independent scipy reference.

Input u(t) = 3 sin(2t) + 2 N and the disturbed-case w1..w3 (eq. 39), held constant
over each communication step by the FMU and by the reference alike.

Tolerances (stated):
- Co-Simulation (FMU rel_tol = 1e-10, abs_tol = 1e-12; reference DOP853 rtol 1e-12):
  every output within 1e-6 of its range over the run, at every communication point.
- Model Exchange through fmpy's CVODE (relative_tolerance 1e-10, constant inputs
  u = 2 N, w = 0): within 1e-5 of each output's range.
- Exact-model switching instants (|Delta| = c/2): within 1e-8 s of the reference's
  solve_ivp event times.
"""

import fmpy
import numpy as np
import pytest

import fmus_reference as ref
from fmus_driver import Driver

CS_TOL = 1e-6
ME_TOL = 1e-5
EVENT_TOL = 1e-8
SOLVER = dict(rel_tol=1e-10, abs_tol=1e-12)

# (communication step, number of steps): 1e-4 over 0.3 s (three switchings of the contact
# model, at 0.038, 0.093 and 0.250 s), the others over 3 s
GRIDS = [(1e-4, 3000), (1e-3, 3000), (1e-2, 300), (0.0037, 811)]
#: the default suite runs every contact model on the coarse grids and the exact switching
#: model (1, whose instants the FMU locates) on the 3000-step grids too; the smooth
#: models 2 and 3 on those are slow (a reference is 3000 solve_ivp calls, about 2 s of CPU)
CASES = [pytest.param(h, n, model, marks=[pytest.mark.slow] if n == 3000 and model != 1 else [])
         for h, n in GRIDS for model in (1, 2, 3)]

_reference_cache = {}


def reference(h, n, model):
    key = (h, n, model)
    if key not in _reference_cache:
        _reference_cache[key] = ref.simulate_zoh(h, n, model)
    return _reference_cache[key]


def run_cs(fmu_path, h, n, model, record_events=False):
    """Step the CS FMU on t_k = k h with ZOH inputs; return outputs (8 x (n+1)), events."""
    d = Driver(fmu_path, "CS")
    try:
        d.setup(0.0, contact_model=model, **SOLVER)
        out = np.empty((8, n + 1))
        out[:, 0] = d.get(*ref.OUTPUTS)
        events, n_switch = [], 0
        for k in range(n):
            t = k * h
            w = ref.w_disturbed(t)
            d.set(u=ref.u_signal(t), w1=w[0], w2=w[1], w3=w[2], w4=w[3])
            d.step(t, h)
            out[:, k + 1] = d.get(*ref.OUTPUTS)
            if record_events:
                count, t_sw = d.get("n_switch", "t_switch")
                assert count - n_switch <= 1, f"two switchings within one step before t={t + h}"
                if count > n_switch:
                    events.append(t_sw)
                n_switch = count
        return out, np.array(events)
    finally:
        d.close()


def assert_close(out, expected, tol, label):
    for i, name in enumerate(ref.OUTPUTS):
        span = np.ptp(expected[i])
        err = np.max(np.abs(out[i] - expected[i]))
        assert err <= tol * span, f"{label}: {name} error {err:.3g} > {tol:g} x range {span:.3g}"


@pytest.mark.parametrize("h,n,model", CASES)
@pytest.mark.parametrize("version", [2, 3])
def test_cs_matches_reference(two_mass_fmu, version, h, n, model):
    t, expected, _ = reference(h, n, model)
    out, _ = run_cs(two_mass_fmu[version], h, n, model)
    assert_close(out, expected, CS_TOL, f"FMI{version} CS h={h} model={model}")


def test_motion_closes_and_opens_contact():
    """The test motion crosses both edges of the dead band, in both directions."""
    _, expected, events = reference(1e-3, 3000, 1)
    delta, half = expected[7], ref.PAPER["c"] / 2
    for edge in (half, -half):
        s = np.sign(delta - edge)
        assert np.any(np.diff(s) > 0) and np.any(np.diff(s) < 0), f"delta never crosses {edge}"
    assert len(events) >= 6


@pytest.mark.parametrize("version", [2, 3])
def test_exact_model_switching_instants(two_mass_fmu, version):
    _, _, expected = reference(1e-3, 3000, 1)
    _, events = run_cs(two_mass_fmu[version], 1e-3, 3000, 1, record_events=True)
    assert len(events) == len(expected), (events, expected)
    np.testing.assert_allclose(events, expected, rtol=0, atol=EVENT_TOL)


def test_switching_located_inside_coarse_steps(two_mass_fmu):
    """With H = 0.01 the located instants are not grid points and still match."""
    _, _, expected = reference(0.01, 300, 1)
    _, events = run_cs(two_mass_fmu[2], 0.01, 300, 1, record_events=True)
    assert len(events) == len(expected)
    np.testing.assert_allclose(events, expected, rtol=0, atol=EVENT_TOL)
    off_grid = np.abs(events / 0.01 - np.round(events / 0.01)) * 0.01
    assert np.all(off_grid > 1e-6)


def _const_input(t):
    return 2.0


def _no_w(t):
    return (0.0, 0.0, 0.0, 0.0)


def me_reference(h, n, model):
    """The reference of the constant-input case (u = 2 N, w = 0), computed once per
    model for both FMI versions: ``(t, outputs, events)``."""
    key = ("me", h, n, model)
    if key not in _reference_cache:
        _reference_cache[key] = ref.simulate_zoh(h, n, model, u=_const_input, w=_no_w)
    return _reference_cache[key]


@pytest.mark.parametrize("model", [1, 2, 3])
@pytest.mark.parametrize("version", [2, 3])
def test_model_exchange_cvode(two_mass_fmu, version, model):
    h, n = 0.01, 300
    _, expected, ref_events = me_reference(h, n, model)
    res = fmpy.simulate_fmu(str(two_mass_fmu[version]), fmi_type="ModelExchange",
                            solver="CVode", relative_tolerance=1e-10, stop_time=n * h,
                            output_interval=h, start_values={"u": 2.0, "contact_model": model},
                            output=list(ref.OUTPUTS))
    time = res["time"]
    grid = np.arange(n + 1) * h
    # fmpy adds rows at events (a repeated time stamp); keep the last row per grid time
    rows = [np.flatnonzero(np.abs(time - tk) < 1e-9)[-1] for tk in grid]
    out = np.vstack([res[name][rows] for name in ref.OUTPUTS])
    assert_close(out, expected, ME_TOL, f"FMI{version} ME model={model}")
    if model == 1:
        me_events = np.unique(time[:-1][np.diff(time) == 0])
        np.testing.assert_allclose(me_events, ref_events, rtol=0, atol=1e-6)
