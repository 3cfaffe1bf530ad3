"""The compiled loop (cosim.master.compiled) against the Python loop: the same runs, bit
for bit (results, statuses, messages, partial results), and the Python loop wherever
the compiled one does not apply."""

from __future__ import annotations

import logging
import math
import pathlib
import re

import numpy as np
import pytest

from cosim.component import Component
from cosim.effects import EffectConfig
from cosim.errors import SignalNotFinite, StepFailed
from cosim.fmu_component import FMUComponent
from cosim.kernel import ADVANCE, OUTPUTS, CompiledKernel, kernel_signature
from cosim.master import Connection, Master, MasterOptions
from cosim.master.compiled import CompiledStepper
from cosim.master.loop import Stepper
from cosim.mock import MockComponent
from cosim.recording import RecordOptions
from cosim.sources import Expression, Sine
from fmus.build import build_cached

numba = pytest.importorskip("numba")

ROOT = pathlib.Path(__file__).resolve().parents[2]
H = 1e-3


@pytest.fixture(scope="module")
def pd_fmu(tmp_path_factory):
    """bench/models/PDController (u = -Kp (x2 - r) - Kd v2): ``{2: path, 3: path}``."""
    return {v: build_cached(ROOT / "bench" / "models" / "PDController", v)
            for v in (2, 3)}


def pd_loop(plant, pd, *, stop=2.0, effects=None, ctrl_period=None, delay=None,
            reference=None, **options):
    """The plant FMU under the PD FMU; the reference from a tabulated source."""
    comps = [reference or Sine("ref", amplitude=0.2, frequency=0.5, offset=0.1),
             FMUComponent("plant", plant),
             FMUComponent("ctrl", pd, sample_period=ctrl_period,
                          parameters={"Kp": 40.0, "Kd": 8.0})]
    eff = effects or {}
    conns = [Connection("plant", "x2", "ctrl", "x2", effects=eff.get("x2", EffectConfig())),
             Connection("plant", "v2", "ctrl", "v2"),
             Connection("ref", "y", "ctrl", "r"),
             Connection("ctrl", "u", "plant", "u", effects=eff.get("u", EffectConfig()))]
    return comps, conns, {"computation_delay": delay or {}}, options


def run_both(build, stop=2.0, expect_compiled=True):
    """Run ``build()`` (components, connections, master kwargs, options) with the
    compiled loop and with the Python loop; return both results (or exceptions)."""
    out = {}
    for compiled in (True, False):
        comps, conns, kwargs, options = build()
        options.setdefault("recording", RecordOptions())
        m = Master(comps, conns, MasterOptions(stop=stop, step=H, compiled=compiled,
                                               **options), **kwargs)
        try:
            m.initialize()
            want = CompiledStepper if compiled and expect_compiled else Stepper
            assert type(m._stepper) is want
            m.advance()
            out[compiled] = m.result()
        except Exception as exc:  # noqa: BLE001 - compared below
            out[compiled] = exc
        finally:
            m.terminate()
    return out[True], out[False]


def assert_same(a, b):
    """Two results (or exceptions with partial results) equal bit for bit; a failure's
    messages compared without the raising line (``ComponentRaised.location``): a
    kernel's step error is described, not raised in Python, so the compiled loop's
    message has none where the Python loop's has one."""
    located = [f" ({e.location})" for e in (a, b) if getattr(e, "location", "")]

    def plain(text):
        for where in located:
            text = text.replace(where, "", 1) if isinstance(text, str) else text
        return text

    if isinstance(a, Exception):
        assert type(a) is type(b) and plain(str(a)) == plain(str(b))
        a, b = a.result, b.result

    assert (a.status, plain(a.message), a.failure_time) == (b.status, plain(b.message),
                                                            b.failure_time)
    assert a.data.dtype == b.data.dtype and len(a.data) == len(b.data)
    for name in a.data.dtype.names:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)
    strip = lambda md: {k: plain(v) for k, v in md.items() if k != "wall_time_s"}  # noqa: E731
    assert strip(a.metadata) == strip(b.metadata)


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_pd_loop_bit_identical(two_mass_fmu, pd_fmu, fmi_version):
    """Two FMUs and a tabulated source, every output and an input recorded: every
    value equal bit for bit, and the loop is the plant's physics (x2 tends to r)."""
    rec = RecordOptions(signals=("plant.x2", "plant.v2", "ctrl.u", "ref.y", "ctrl.r"))
    a, b = run_both(lambda: pd_loop(two_mass_fmu[fmi_version], pd_fmu[fmi_version],
                                    recording=rec))
    assert_same(a, b)
    assert len(a["time"]) == 2001 and a.status == "ok"
    np.testing.assert_array_equal(a["ctrl.r"], a["ref.y"])      # the input as received
    np.testing.assert_array_equal(a["time"], np.arange(2001) * H)


def test_multirate_computation_delay_and_effects(two_mass_fmu, pd_fmu):
    """A controller at 5 H with a computation delay of 2 samples, a source at 3 H, a
    delayed, quantized and saturated connection, recording every 3rd point: bit for
    bit."""
    effects = {"x2": EffectConfig(delay_steps=3, quantization=1e-3),
               "u": EffectConfig(saturation=(-2.0, 1.5))}
    rec = RecordOptions(signals=("plant.x2", "ctrl.u", "plant.u", "ctrl.x2"), every=3)
    ref = lambda: Sine("ref", amplitude=0.2, frequency=0.5, offset=0.1,  # noqa: E731
                       sample_period=3 * H)  # tabulated, due every 3rd point
    a, b = run_both(lambda: pd_loop(two_mass_fmu[2], pd_fmu[2], effects=effects,
                                    ctrl_period=5 * H, delay={"ctrl": 2}, recording=rec,
                                    reference=ref()))
    assert_same(a, b)
    u = a["plant.u"]
    assert u.max() == 1.5 and u.min() >= -2.0          # the saturation acted
    q = a["ctrl.x2"] / 1e-3
    np.testing.assert_array_equal(q, np.round(q))       # the quantization acted


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_dostep_error_same_failure(build_test_fmu, fmi_version):
    """StepError fails in doStep at t = 0.01: the same StepFailed (call, status, the
    FMU's log) and the same partial result; with on_failure = "diverged" the same
    diverged result."""
    def build(on_failure="error"):
        return ([Sine("src", amplitude=1.0, frequency=1.0, offset=1.0),
                 FMUComponent("plant", build_test_fmu("StepError", fmi_version),
                              parameters={"t_fail": 0.0105})],
                [Connection("src", "y", "plant", "u")], {}, {"on_failure": on_failure})

    a, b = run_both(build, stop=0.05)
    assert isinstance(a, StepFailed) and a.call == f"fmi{fmi_version}DoStep"
    assert a.status == "Error" and a.time == 0.01 and "DoStep" in a.log
    assert_same(a, b)
    assert len(a.result["time"]) == 11
    assert_same(*run_both(lambda: build("diverged"), stop=0.05))


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_non_finite_output_and_divergence(build_test_fmu, fmi_version):
    """A NaN output (checked by the master) and an output beyond the divergence limit:
    the same SignalNotFinite / diverged status at the same point."""
    def build(**options):
        return ([Sine("src", amplitude=1.0, frequency=2.0, offset=1.5),
                 FMUComponent("f", build_test_fmu("NaNOutput", fmi_version),
                              parameters={"t_nan": 0.0203})],
                [Connection("src", "y", "f", "u")], {}, options)

    a, b = run_both(build, stop=0.05)
    assert isinstance(a, SignalNotFinite) and a.time == pytest.approx(0.021)
    assert_same(a, b)
    a, b = run_both(lambda: build(divergence_limit=1.6), stop=0.05)
    assert a.status == "diverged" and "exceeds the divergence limit 1.6" in a.message
    assert_same(a, b)


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_fmu_terminates_the_run(fmi_version, tmp_path):
    """EarlyStop (tests/conformance) ends the run at t = 0.35 from inside doStep: status
    "terminated", the last row at its time, as the Python loop."""
    model = ROOT / "tests" / "conformance" / "models" / "EarlyStop"
    path = build_cached(model, fmi_version)
    a, b = run_both(lambda: ([FMUComponent("e", path)], [], {}, {}), stop=1.0)
    assert a.status == "terminated" and abs(a["time"][-1] - 0.35) < 1e-12
    assert_same(a, b)


# ------------------------------------------------------------ a component with a kernel
class PIKernelController(Component):
    """u = -kp (x2 - r) - kd v2 + ki z, dz/dt = r - x2 (forward Euler over each sample);
    the integral must stay within [-zmax, zmax] (else ``step`` raises); a non-finite x2
    makes ``evaluate`` raise.  Its kernel does the same operations in the same order."""

    input_names = ("x2", "v2", "r")
    output_names = ("u", "z")
    direct_feedthrough = {"u": frozenset({"x2", "v2", "r"})}
    input_start = {"x2": 0.0, "v2": 0.0, "r": 0.0}

    def __init__(self, name, kp=40.0, kd=8.0, ki=20.0, zmax=1e3, sample_period=None,
                 with_kernel=True):
        self.name, self.sample_period, self.with_kernel = name, sample_period, with_kernel
        self.gains = (kp, kd, ki, zmax)

    def setup(self, start_time):
        self.z, self.u = 0.0, np.zeros(3)

    def set_inputs(self, values):
        self.u = np.array(values, dtype=float)

    def evaluate(self):
        kp, kd, ki, _ = self.gains
        x2, v2, r = (float(x) for x in self.u)
        if not math.isfinite(x2):
            raise ValueError("x2 is not finite")
        return np.array([-kp * (x2 - r) - kd * v2 + ki * self.z, self.z])

    def step(self, time, step_size):
        z = self.z + step_size * (float(self.u[2]) - float(self.u[0]))
        if abs(z) > self.gains[3]:
            raise ValueError("the integral left [-zmax, zmax]")
        self.z = z

    def get_state(self):
        return (self.z, self.u.copy())

    def set_state(self, state):
        self.z, self.u = state[0], state[1].copy()

    def compiled_kernel(self):
        if not self.with_kernel:
            return None

        def store(data):
            self.z = float(data[4])

        return CompiledKernel(_pi_kernel(), np.array([*self.gains, self.z]), store,
                              lambda code: ValueError("the integral left [-zmax, zmax]"))


_KERNEL = []


def _pi_kernel():
    if not _KERNEL:
        @numba.cfunc(kernel_signature(), cache=True)
        def kernel(data, n_data, inputs, n_inputs, outputs, n_outputs, t, h, action):
            kp, kd, ki, zmax, z = data[0], data[1], data[2], data[3], data[4]
            x2, v2, r = inputs[0], inputs[1], inputs[2]
            if action == OUTPUTS:
                if not math.isfinite(x2):
                    return 1
                outputs[0] = -kp * (x2 - r) - kd * v2 + ki * z
                outputs[1] = z
                return 0
            if action == ADVANCE:
                z = z + h * (r - x2)
                if abs(z) > zmax:
                    return 2
                data[4] = z
                return 0
            return 3

        _KERNEL.append(kernel)
    return _KERNEL[0]


def kernel_loop(plant, *, zmax=1e3, ctrl_period=None, delay=None, with_kernel=True,
                **options):
    comps = [Expression("ref", expression="0.1 + 0.2*sin(t)"), FMUComponent("plant", plant),
             PIKernelController("ctrl", zmax=zmax, sample_period=ctrl_period,
                                with_kernel=with_kernel)]
    conns = [Connection("plant", "x2", "ctrl", "x2"), Connection("plant", "v2", "ctrl", "v2"),
             Connection("ref", "y", "ctrl", "r"), Connection("ctrl", "u", "plant", "u")]
    return comps, conns, {"computation_delay": delay or {}}, options


def test_kernel_component_bit_identical(two_mass_fmu):
    """The kernel's operations are the Python methods' in the same order: bit for bit,
    at every point and multi-rate with a computation delay."""
    assert_same(*run_both(lambda: kernel_loop(two_mass_fmu[2]), stop=3.0))
    a, b = run_both(lambda: kernel_loop(two_mass_fmu[3], ctrl_period=4 * H,
                                        delay={"ctrl": 1}), stop=3.0)
    assert_same(a, b)
    assert a["ctrl.z"][-1] != 0.0


def test_kernel_errors_raise_as_in_python(two_mass_fmu):
    """A kernel's ADVANCE error raises the exception its describe_error gives, as the
    Python step: the same StepFailed (ComponentRaised) at the same point."""
    a, b = run_both(lambda: kernel_loop(two_mass_fmu[2], zmax=0.03), stop=3.0)
    assert isinstance(a, StepFailed) and a.call == "step" and a.status == "ValueError"
    assert 1.0 < a.time < 2.0 and str(a).endswith("the integral left [-zmax, zmax]")
    assert a.location == ""
    assert re.fullmatch(r'test_compiled_loop\.py:\d+: raise ValueError\("the integral left '
                        r'\[-zmax, zmax\]"\)', b.location), b.location
    assert_same(a, b)


def test_snapshot_and_restore_between_advances(two_mass_fmu):
    """Advance in pieces, snapshot, run on, restore, run again: the kernel's state and the
    FMU's are those of the Python loop at every step (the compiled loop asks the kernel
    again after the rollback)."""
    results = {}
    for compiled in (True, False):
        comps, conns, kwargs, _ = kernel_loop(two_mass_fmu[2])
        m = Master(comps, conns, MasterOptions(stop=1.0, step=H, compiled=compiled), **kwargs)
        m.initialize()
        m.advance(300)
        snap = m.snapshot()
        m.advance(400)
        z_before = comps[2].z
        m.restore(snap)
        m.advance()
        results[compiled] = (m.result(), z_before, comps[2].z)
        m.terminate()
    (a, za, za_end), (b, zb, zb_end) = results[True], results[False]
    assert_same(a, b)
    assert za == zb and za_end == zb_end


def test_where_the_python_loop_runs(two_mass_fmu, pd_fmu, caplog, monkeypatch):
    """A component without kernel, Jacobi, simulation.compiled = false and COSIM_NUMBA=0
    run the Python loop, the INFO log saying why (``cosim -v run``); a short run is
    compiled."""
    def loop_of(build, **options):
        comps, conns, kwargs, _ = build()
        m = Master(comps, conns, MasterOptions(stop=0.01, step=H, **options), **kwargs)
        with caplog.at_level(logging.DEBUG, logger="cosim.master.compiled"):
            caplog.clear()
            m.initialize()
        m.terminate()
        return type(m._stepper), caplog.records[-1].getMessage()

    mock = lambda: ([MockComponent("m", inputs=())], [], {}, {})  # noqa: E731
    kernel = lambda: kernel_loop(two_mass_fmu[2])  # noqa: E731
    assert loop_of(mock) == (Stepper, "master loop: Python (component 'm' (MockComponent) "
                                      "has no compiled kernel)")
    assert loop_of(kernel) == (CompiledStepper, "master loop: compiled")
    assert loop_of(kernel, ordering="jacobi") == (Stepper, "master loop: Python (Jacobi "
                                                           "ordering)")
    assert loop_of(kernel, compiled=False) == (Stepper, "master loop: Python "
                                                        "(simulation.compiled = false)")
    pd = lambda: pd_loop(two_mass_fmu[2], pd_fmu[2])  # noqa: E731
    assert loop_of(pd, compiled=True) == (CompiledStepper, "master loop: compiled")
    # a short run is compiled too (no threshold of points: loading numba and the
    # compiled loop from their caches costs less than the Python loop on Fig. 6)
    assert loop_of(kernel) == (CompiledStepper, "master loop: compiled")
    assert loop_of(kernel, compiled=True) == (CompiledStepper, "master loop: compiled")
    monkeypatch.setenv("COSIM_NUMBA", "0")
    assert loop_of(kernel, compiled=True) == (Stepper, "master loop: Python (numba is not "
                                                       "installed, or COSIM_NUMBA=0)")


def test_scenario_option(write_scenario, two_mass_fmu):
    """simulation.compiled in a scenario: true / false, anything else a clear error; it
    is no part of the scenario's key (stored sweep results stay valid)."""
    import cosim
    from cosim.errors import ConfigError

    text = (f'[simulation]\nstop = 0.01\nstep = 0.001\ncompiled = {{}}\n'
            f'[components.plant]\nfmu = "{two_mass_fmu[2]}"\n'
            f'[components.plant.start]\nu = 1.0\n')
    keys = set()
    for value, want in (("true", True), ("false", False)):
        scenario = cosim.load_scenario(write_scenario(text.format(value)))
        assert scenario.spec.options.compiled is want
        keys.add(scenario.key())
    scenario = cosim.load_scenario(write_scenario(text.replace("compiled = {}\n", "")))
    assert scenario.spec.options.compiled is None
    assert keys == {scenario.key()}
    with pytest.raises(ConfigError, match="simulation.compiled"):
        cosim.load_scenario(write_scenario(text.format('"yes"')))


def test_kernel_output_error_runs_the_point_in_python(build_test_fmu):
    """A kernel refusing its inputs (a NaN from the NaNOutput FMU, before the master's
    check sees it) makes the compiled loop run that point in Python: the component's own
    evaluate raises, the same failure as in the Python loop."""
    def build():
        comps = [Sine("src", amplitude=1.0, frequency=2.0, offset=1.5),
                 FMUComponent("f", build_test_fmu("NaNOutput", 2),
                              parameters={"t_nan": 0.0203}),
                 PIKernelController("ctrl")]
        return comps, [Connection("src", "y", "f", "u"), Connection("f", "y", "ctrl", "x2")], \
            {}, {}

    a, b = run_both(build, stop=0.05)
    assert isinstance(a, StepFailed) and a.call == "evaluate" and a.component == "ctrl"
    assert str(a).endswith("x2 is not finite") and a.time == pytest.approx(0.021)
    assert_same(a, b)


def test_streamed_result_identical(tmp_path, two_mass_fmu, pd_fmu):
    """Streamed to disk (the recorder's rows arrive in blocks): the same CSV, byte for
    byte, over several compiled stretches."""
    import cosim

    texts = {}
    for compiled in ("true", "false"):
        text = (f'connections = ["plant.x2 -> ctrl.x2", "plant.v2 -> ctrl.v2", '
                f'"ref.y -> ctrl.r", "ctrl.u -> plant.u"]\n'
                f'[simulation]\nstop = 10.0\nstep = 0.001\ncompiled = {compiled}\n'
                f'[components.ref]\nsource = "sine"\namplitude = 0.2\noffset = 0.1\n'
                f'[components.plant]\nfmu = "{two_mass_fmu[2]}"\n'
                f'[components.ctrl]\nfmu = "{pd_fmu[2]}"\n'
                f'[recording]\nevery = 7\n')
        path = tmp_path / f"{compiled}.toml"
        path.write_text(text)
        result = cosim.load_scenario(path).run(tmp_path / compiled, plots=False)
        assert result.status == "ok" and len(result["time"]) == 1429
        texts[compiled] = (tmp_path / compiled / "result.csv").read_bytes()
    assert texts["true"] == texts["false"]


def _figure_runs(file, variant=None, **overrides):
    import cosim

    scenario = cosim.load_scenario(ROOT / "scenarios" / file)
    if variant:
        scenario = scenario.with_variant(variant)
    out = []
    for compiled in (True, False):
        m = scenario.with_overrides({"simulation.compiled": compiled, **overrides}
                                    ).build_master()
        m.initialize()
        assert type(m._stepper) is (CompiledStepper if compiled else Stepper)
        m.advance()
        m.terminate()
        out.append(m.result())
    return out


@pytest.mark.parametrize("variant", [None, "smc_hinf"])
def test_paper_controllers_with_their_kernels(variant):
    """Fig. 6 (SMC; SMC + H-infinity state feedback, whose kernels are bit-identical to
    their Python methods), 3 s with a computation delay and the controller at 2 H: the
    compiled loop's results equal the Python loop's bit for bit."""
    a, b = _figure_runs("rascon2012_fig6.toml", variant, **{
        "simulation.stop": 3.0, "components.ctrl.computation_delay": 1,
        "components.ctrl.sample_period": 2e-3})
    assert_same(a, b)
    assert a.status == "ok" and np.abs(a["ctrl.q6"]).max() > 0.1


def test_output_feedback_within_the_kernels_tolerance():
    """Fig. 4 (output feedback): the kernel's u_inf = -g2' P xi is a BLAS dot that may sum
    in another order than numpy's (cosim.kernel: within 2e-15 sum |g_i xi_i| per sample);
    over 3 s of the closed loop every signal stays within 1e-12 of the Python loop's
    (|u| up to 13 N, |q6| up to 0.37 m; bit for bit where the BLAS sum alike)."""
    a, b = _figure_runs("rascon2012_fig4.toml", **{"simulation.stop": 3.0})
    assert a.status == b.status == "ok"
    for name in a.data.dtype.names:
        np.testing.assert_allclose(a[name], b[name], rtol=0, atol=1e-12, err_msg=name)


def test_fmu_call_that_never_returns_in_the_compiled_loop(build_test_fmu, tmp_path):
    """The compiled loop runs without the GIL, as the Python loop's FMU calls: an FMU
    call that never returns (StepCrash mode 4 from t = 0.5) is ended by `cosim run
    --timeout` (exit 124, status "timeout") with every row computed: those of the
    hanging stretch are handed to the recorder by the watchdog."""
    import json
    import os
    import subprocess
    import sys as _sys

    from fmpy.util import read_csv

    from cosim.watchdog import TIMEOUT_EXIT

    # The limit covers the process's start-up and numba's loading of the compiled loop
    # as well: it is long enough for those on a loaded machine; the FMU sleeps forever
    # from t = 0.5, so the limit is always reached in the hanging call, at no CPU cost.
    LIMIT = 20
    fmu = build_test_fmu("StepCrash", 2)
    scenario = tmp_path / "hang.toml"
    scenario.write_text(f'connections = ["src.y -> plant.u"]\n[simulation]\nstop = 1.0\n'
                        f'step = 0.001\ncompiled = true\n[components.src]\nsource = '
                        f'"constant"\nvalue = 2.0\n[components.plant]\nfmu = "{fmu}"\n'
                        f'parameters = {{ mode = 4, t_fail = 0.5 }}\n')
    out = tmp_path / "out"
    proc = subprocess.run([_sys.executable, "-m", "cosim.cli", "-vv", "run", str(scenario),
                           "--out", str(out), "--no-plots", "--timeout", str(LIMIT)],
                          capture_output=True, text=True, timeout=LIMIT + 120,
                          env={**os.environ, "PYTHONFAULTHANDLER": ""})
    assert proc.returncode == TIMEOUT_EXIT
    assert "master loop: compiled" in proc.stderr
    meta = json.loads((out / "result.json").read_text())
    assert meta["status"] == "timeout"
    assert meta["message"] == (f"timeout after {LIMIT} s; plant: fmi2DoStep at t = 0.499 "
                               "did not return, process ended")
    data = read_csv(out / "result.csv")
    assert len(data) == meta["rows"] == 500  # the hanging stretch's rows too
    np.testing.assert_array_equal(data["time"], np.arange(len(data)) * H)
    np.testing.assert_allclose(data["plant.x"], 2 * data["time"], rtol=1e-12, atol=1e-14)
