"""The short way to write a controller (cosim.sampled_controller / cosim.Controller):
the PD of issue 13 on TwoMassContact gives, bit for bit, what a hand-written fmpy loop
with the same sample-and-hold semantics gives; defaults, units, state, errors."""

from __future__ import annotations

import shutil
import tempfile
import textwrap

import fmpy
import numpy as np
import pytest
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

import cosim
import cosim.components.controller
from cosim.errors import ConfigError

H, T, STOP = 1e-3, 5e-3, 2.0
KP, KD, R = 40.0, 8.0, 0.3
OUTPUTS = ("x1", "x2", "v1", "v2", "Fd1", "Fd2", "f", "delta")


def _docstring_example(doc: str) -> str:
    """The first literal block (after ``::``) of a docstring, dedented."""
    lines = doc.split("::\n", 1)[1].splitlines()
    block = []
    for line in lines[1:]:                    # the blank line after ``::``
        if line and not line.startswith("    "):
            break
        block.append(line)
    return textwrap.dedent("\n".join(block)).strip() + "\n"


#: The PD of cosim.components.controller's docstring, tested as written there
PD_SOURCE = _docstring_example(cosim.components.controller.__doc__)

SCENARIO = '''
connections = ["plant.x2 -> pd.x2", "plant.v2 -> pd.v2", "pd.u -> plant.u"]
[simulation]
stop = {stop}
step = {h}
[components.plant]
fmu = "{fmu}"
[components.pd]
class = "mypd:PD"
sample_period = {T}
'''


def fmpy_pd_loop(fmu_path) -> tuple[np.ndarray, np.ndarray]:
    """The reference: fmpy's FMU2Slave/FMU3Slave stepped by hand with t_n = n H,
    h_n = t_{n+1} - t_n (the master's steps, as fmpy.simulate_fmu's);
    at every T = 5 H the PD reads x2, v2 at t_n and its u is held until the next sample.
    Returns (outputs at t_n, n = 0..N; u at t_n)."""
    md = fmpy.read_model_description(str(fmu_path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzip = tempfile.mkdtemp(prefix="pd-ref-")
    try:
        fmpy.extract(str(fmu_path), unzip)
        v3 = md.fmiVersion.startswith("3")
        args = dict(guid=md.guid, unzipDirectory=unzip,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="plant")
        fmu = FMU3Slave(**args) if v3 else FMU2Slave(**args)
        fmu.instantiate()
        get, set_ = (fmu.getFloat64, fmu.setFloat64) if v3 else (fmu.getReal, fmu.setReal)
        if v3:
            fmu.enterInitializationMode(startTime=0.0)
        else:
            fmu.setupExperiment(startTime=0.0)
            fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        n_steps = round(STOP / H)
        per = round(T / H)
        out_vrs = [vr[n] for n in OUTPUTS]
        ys, us = np.empty((n_steps + 1, len(OUTPUTS))), np.empty(n_steps + 1)
        u = 0.0
        for n in range(n_steps + 1):
            y = get(out_vrs)
            if n % per == 0:
                x2, v2 = y[1], y[3]
                u = -KP * (x2 - R) - KD * v2
            ys[n], us[n] = y, u
            if n == n_steps:
                break
            set_([vr["u"]], [u])
            fmu.doStep(n * H, (n + 1) * H - n * H)
        fmu.terminate()
        fmu.freeInstance()
        return ys, us
    finally:
        shutil.rmtree(unzip, ignore_errors=True)


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_short_form_pd_matches_fmpy_loop_bit_for_bit(tmp_path, two_mass_fmu, fmi_version):
    (tmp_path / "mypd.py").write_text(PD_SOURCE)
    (tmp_path / "pd.toml").write_text(SCENARIO.format(stop=STOP, h=H, T=T,
                                                      fmu=two_mass_fmu[fmi_version]))
    result = cosim.load_scenario(tmp_path / "pd.toml").run()
    ys, us = fmpy_pd_loop(two_mass_fmu[fmi_version])
    assert len(result.data) == len(us) == round(STOP / H) + 1
    np.testing.assert_array_equal(result["time"], np.arange(len(us)) * H)
    np.testing.assert_array_equal(result["pd.u"], us)
    for k, name in enumerate(OUTPUTS):
        np.testing.assert_array_equal(result[f"plant.{name}"], ys[:, k], err_msg=name)
    # not trivial: the loop moved mass 2 towards r, u changed at every sample and was
    # held in between
    assert abs(result["plant.x2"][-1] - R) < 0.01 and np.ptp(result["plant.x2"]) > 0.05
    u = result["pd.u"]
    assert np.all(u[1:5] == u[0]) and u[5] != u[4]
    assert result.metadata["components"]["pd"]["units"]["kp"] == "N/m"


def test_defaults_ports_parameters_units():
    @cosim.sampled_controller(inputs=["a", "b"], outputs=["u", "w"],
                              parameters={"k": 2.0, "n": 3, "mode": "x", "on": True},
                              units={"a": "m", "u": "N", "k": "N/m"})
    def Law(t, y, p):
        """Two outputs."""
        return {"u": p.k * y.a + y["b"], "w": float(p.n)}

    c = Law("c", sample_period=0.01)
    assert isinstance(c, cosim.SampledController) and issubclass(Law, cosim.Controller)
    assert c.input_names == ("a", "b") and c.output_names == ("u", "w")
    assert c.direct_feedthrough == {"u": frozenset("ab"), "w": frozenset("ab")}
    assert c.input_start == {} and c.params == {"k": 2.0, "n": 3, "mode": "x", "on": True}
    c.setup(0.0)
    np.testing.assert_array_equal(c.evaluate(), [0.0, 3.0])  # zero start inputs
    c.set_inputs(np.array([1.5, 0.25]))
    np.testing.assert_array_equal(c.evaluate(), [3.25, 3.0])
    assert Law.__doc__ == "Two outputs." and "k [N/m] = 2.0" in Law.interface()
    assert Law("c", k=4).params["k"] == 4.0  # an int for a real parameter
    with pytest.raises(TypeError, match="unknown parameter 'kk'"):
        Law("c", kk=1.0)
    with pytest.raises(ConfigError, match="parameter 'n' must be an integer"):
        Law("c", n=1.5)
    assert cosim.Parameter is __import__("controllers.base").base.Parameter


def test_stateful_law_and_declared_feedthrough():
    """A discrete integrator u_k = ki z_k, z_{k+1} = z_k + h e_k: no feedthrough."""

    class Integrator(cosim.Controller):
        inputs = ["e"]
        outputs = ["u"]
        parameters = {"ki": 3.0}
        state = {"z": 0.5}
        start = {"e": 1.0}
        feedthrough = False

        def law(self, t, y, p, x, h):
            return p.ki * x.z, {"z": x.z + h * y.e}

    c = Integrator("i", sample_period=0.1)
    assert c.direct_feedthrough == {} and c.input_start == {"e": 1.0}
    c.setup(0.0)
    z, es = 0.5, [1.0, -2.0, 0.5, 4.0]
    for k, e in enumerate(es):
        c.set_inputs(np.array([e]))
        assert c.evaluate()[0] == 3.0 * z
        snap = c.get_state()
        c.step(0.1 * k, 0.1)
        z = z + 0.1 * e
    c.set_state(snap)  # rollback one sample
    assert c.evaluate()[0] == 3.0 * (z - 0.1 * es[-1])


def test_declaration_mistakes():
    with pytest.raises(TypeError, match="identifiers"):
        cosim.sampled_controller(inputs=["der(x)"], outputs=["u"])(lambda t, y, p: 0.0)
    with pytest.raises(TypeError, match="not declared"):
        cosim.sampled_controller(inputs=["x"], outputs=["u"], units={"q": "m"})(
            lambda t, y, p: 0.0)

    @cosim.sampled_controller(inputs=["x"], outputs=["u", "w"])
    def Bad(t, y, p):
        return 1.0

    c = Bad("b")
    c.setup(0.0)
    with pytest.raises(ValueError, match="returned 1 values; expected 2"):
        c.evaluate()


def test_cosim_info_on_a_controller_class(tmp_path, monkeypatch, capsys):
    from cosim.cli import main

    (tmp_path / "mypd.py").write_text(PD_SOURCE)
    monkeypatch.chdir(tmp_path)
    assert main(["info", "mypd:PD"]) == 0
    assert capsys.readouterr().out.splitlines() == [
        "PD", "  input  x2 [m] (start 0)", "  input  v2 [m/s] (start 0)",
        "  output u [N] (depends on: v2, x2)", "  parameter kp [N/m] = 40.0",
        "  parameter kd [N.s/m] = 8.0", "  parameter r [m] = 0.3"]
    assert main(["info", "controllers.smc:SlidingModeController"]) == 0
    out = capsys.readouterr().out
    assert "  output u (depends on: Fd1, v1, v2, x1, x2)" in out and "parameter beta" in out
    assert main(["info", "mypd:Nope"]) == 2
    assert "info: module 'mypd' has no class 'Nope' (classes there: PD)" in \
        capsys.readouterr().err


INTEGRATOR = '''
import cosim


class Integrator(cosim.Controller):
    inputs = ["e"]
    outputs = ["u"]
    parameters = {"ki": 2.0}
    state = {"z": 0.0}
    feedthrough = False

    def law(self, t, y, p, x, h):
        return p.ki * x.z, {"z": x.z + h * y.e}
'''


def test_state_advances_over_the_actual_interval_with_jitter(tmp_path):
    """With sample-time jitter the law's h is the time to the next instant: integrating
    e = 1 gives u = ki * t at every instant t_k (the nominal period would give ki k T)."""
    (tmp_path / "integ.py").write_text(INTEGRATOR)
    (tmp_path / "s.toml").write_text(
        'connections = ["one.y -> c.e"]\n[simulation]\nstop = 1.0\nstep = 0.001\n'
        '[components.one]\nsource = "constant"\nvalue = 1.0\n'
        '[components.c]\nclass = "integ:Integrator"\nsample_period = 0.01\n'
        'jitter = 0.004\njitter_seed = 3\n')
    r = cosim.load_scenario(tmp_path / "s.toml").run()
    t, u = r.time, r["c.u"]
    instants = np.flatnonzero(np.diff(u) != 0) + 1
    assert len(instants) > 90
    gaps = np.diff(t[instants])
    assert gaps.min() < 0.0095 and gaps.max() > 0.0105  # the jitter really varied h
    np.testing.assert_allclose(u[instants], 2.0 * t[instants], rtol=1e-12, atol=0)
