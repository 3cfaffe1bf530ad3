"""The compiled engine (cosim.master.compiled) against the Python loop's recorded runs
(tests/python_loop_reference.py): the same runs, bit for bit (results, statuses,
messages, partial results)."""

from __future__ import annotations

import math
import pathlib
import re

import numpy as np
import pytest

from cosim.components.component import Component
from cosim.components.kernel import ADVANCE, OUTPUTS, CompiledKernel, kernel_signature
from cosim.components.sources import Expression, Sine
from cosim.errors import SignalNotFinite, StepFailed
from cosim.fmi.fmu_component import FMUComponent
from cosim.master import Connection, Master, MasterOptions
from cosim.master.compiled import CompiledStepper
from cosim.master.effects import EffectConfig
from cosim.results.recording import RecordOptions
from fmus.build import build_cached
from python_loop_reference import python_loop_result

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


def run_both(build, stop=2.0, interpreted=False, **master):
    """Run ``build()`` (components, connections, master kwargs, options) in the compiled
    engine (``interpreted``: the interpreted one; either asserted to be the one that
    ran), ``master`` passed on to :class:`Master`; return its result (or exception) and
    the Python loop's, as recorded (:func:`python_loop_reference.python_loop_result`)."""
    comps, conns, kwargs, options = build()
    options.setdefault("recording", RecordOptions())
    m = Master(comps, conns, MasterOptions(stop=stop, step=H, **options), **kwargs, **master)
    try:
        m.initialize()
        assert type(m._stepper) is CompiledStepper and m._stepper.interpreted == interpreted
        m.advance()
        out = m.result()
    except Exception as exc:  # noqa: BLE001 - compared below
        out = exc
    finally:
        m.terminate()
    return out, python_loop_result()


def _plain_paths(value):
    """``value`` with every absolute path reduced to its file name (the recorded runs
    were made in another folder)."""
    if isinstance(value, dict):
        return {k: _plain_paths(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain_paths(v) for v in value]
    if isinstance(value, str) and value.startswith("/"):
        return pathlib.PurePath(value).name
    return value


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
    strip = lambda md: {k: _plain_paths(plain(v))  # noqa: E731
                        for k, v in md.items() if k != "wall_time_s"}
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


def test_jacobi_bit_identical(two_mass_fmu, pd_fmu):
    """Jacobi compiled (after the start rounds of t0, run in Python) as in Python: the
    PD FMU (feedthrough) at 5 H with a computation delay, effects, a tabulated source;
    and the kernel loop.  Every value bit for bit."""
    effects = {"x2": EffectConfig(delay_steps=2, quantization=1e-3),
               "u": EffectConfig(saturation=(-2.0, 1.5))}
    rec = RecordOptions(signals=("plant.x2", "ctrl.u", "plant.u", "ctrl.x2", "ctrl.r"))
    for ctrl_period, delay in ((None, None), (5 * H, {"ctrl": 1})):
        a, b = run_both(lambda p=ctrl_period, d=delay: pd_loop(
            two_mass_fmu[2], pd_fmu[2], effects=effects, ctrl_period=p, delay=d,
            recording=rec, ordering="jacobi"), stop=0.5)
        assert_same(a, b)
        assert a.status == "ok" and np.ptp(a["plant.x2"]) > 1e-3
    a, b = run_both(lambda: kernel_loop(two_mass_fmu[2], ordering="jacobi"),
                    stop=0.5)
    assert_same(a, b)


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
    again after the rollback): the integral before the rollback (at t = 0.7) and at the
    end are the recorded run's."""
    comps, conns, kwargs, _ = kernel_loop(two_mass_fmu[2])
    m = Master(comps, conns, MasterOptions(stop=1.0, step=H), **kwargs)
    m.initialize()
    assert type(m._stepper) is CompiledStepper
    m.advance(300)
    snap = m.snapshot()
    m.advance(400)
    z_before = comps[2].z
    m.restore(snap)
    m.advance()
    a, z_end = m.result(), comps[2].z
    m.terminate()
    b = python_loop_result()
    assert_same(a, b)
    assert z_before == b["ctrl.z"][700] and z_end == b["ctrl.z"][-1]


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_break_loop_connection_bit_identical(two_mass_fmu, pd_fmu, fmi_version):
    """``break_loop`` on ctrl.u -> plant.u (the PD FMU has direct feedthrough): the plant
    gets u(t_n^-), the controller's output with its inputs as held over the previous
    step (at t0: their start values), in the compiled loop as in the Python loop, bit for
    bit; the lag is real (the run differs from the unbroken loop) and the loop still
    brings x2 to the reference."""
    rec = ("plant.x2", "plant.u", "ctrl.u")

    def loop(broken):
        comps, conns, kwargs, options = pd_loop(
            two_mass_fmu[fmi_version], pd_fmu[fmi_version],
            reference=Sine("ref", amplitude=0.0, frequency=0.5, offset=0.1),
            recording=RecordOptions(signals=rec))
        if broken:
            conns[-1] = Connection("ctrl", "u", "plant", "u", break_loop=True)
        return comps, conns, kwargs, options

    a, b = run_both(lambda: loop(True))
    assert_same(a, b)
    assert a.status == "ok" and len(a["time"]) == 2001
    # the plant's input at t_n is the controller's output with t_{n-1}'s inputs
    assert not np.array_equal(a["plant.u"], a["ctrl.u"])
    unbroken, _ = run_both(lambda: loop(False))
    np.testing.assert_array_equal(unbroken["plant.u"], unbroken["ctrl.u"])
    assert not np.array_equal(a["plant.x2"], unbroken["plant.x2"])
    assert abs(a["plant.x2"][-1] - 0.1) < 0.02 and abs(unbroken["plant.x2"][-1] - 0.1) < 0.02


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
    check sees it) stops the engine, which calls the component's own evaluate with those
    inputs: it raises, the same failure as in the Python loop's recorded run."""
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
    byte, over several compiled stretches as interpreted; the values the Python loop's."""
    import cosim

    texts, results = {}, {}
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
        result = results[compiled] = cosim.load_scenario(path).run(tmp_path / compiled,
                                                                   plots=False)
        assert result.status == "ok" and len(result["time"]) == 1429
        texts[compiled] = (tmp_path / compiled / "result.csv").read_bytes()
    assert texts["true"] == texts["false"]
    python = python_loop_result()
    for name in python.data.dtype.names:
        np.testing.assert_array_equal(results["true"][name], python[name], err_msg=name)


def _figure_runs(file, variant=None, **overrides):
    """The scenario's run in the compiled engine, and the Python loop's as recorded."""
    import cosim

    scenario = cosim.load_scenario(ROOT / "scenarios" / file)
    if variant:
        scenario = scenario.with_variant(variant)
    m = scenario.with_overrides({"simulation.compiled": True, **overrides}).build_master()
    m.initialize()
    assert type(m._stepper) is CompiledStepper and not m._stepper.interpreted
    m.advance()
    m.terminate()
    return m.result(), python_loop_result()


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
    in another order than numpy's (cosim.components.kernel: within 2e-15 sum |g_i xi_i| per sample);
    over 3 s of the closed loop every signal stays within 1e-12 of the Python loop's
    (|u| up to 13 N, |q6| up to 0.37 m; bit for bit where the BLAS sum alike)."""
    a, b = _figure_runs("rascon2012_fig4.toml", **{"simulation.stop": 3.0})
    assert a.status == b.status == "ok"
    for name in a.data.dtype.names:
        np.testing.assert_allclose(a[name], b[name], rtol=0, atol=1e-12, err_msg=name)


def test_fmu_call_that_never_returns_in_the_compiled_loop(build_test_fmu, tmp_path,
                                                           cli_in_fork):
    """The compiled loop runs without the GIL, as the Python loop's FMU calls: an FMU
    call that never returns (StepCrash mode 4 from t = 0.5) is ended by `cosim run
    --timeout` (exit 124, status "timeout") with every row computed: those of the
    hanging stretch are handed to the recorder by the watchdog.  The command runs in a
    fork of this process (``cli_in_fork``; the same limit of a real process:
    tests/master/test_run_process.py)."""
    import json

    from fmpy.util import read_csv

    from cosim.runtime.watchdog import TIMEOUT_EXIT

    # The limit covers numba's loading of the compiled loop as well (when this process
    # has not loaded it): it is long enough for that on a loaded machine; the FMU sleeps
    # forever from t = 0.5, so the limit is always reached in the hanging call, at no CPU
    # cost.
    LIMIT = 20
    fmu = build_test_fmu("StepCrash", 2)
    scenario = tmp_path / "hang.toml"
    scenario.write_text(f'connections = ["src.y -> plant.u"]\n[simulation]\nstop = 1.0\n'
                        f'step = 0.001\ncompiled = true\n[components.src]\nsource = '
                        f'"constant"\nvalue = 2.0\n[components.plant]\nfmu = "{fmu}"\n'
                        f'parameters = {{ mode = 4, t_fail = 0.5 }}\n')
    out = tmp_path / "out"
    proc = cli_in_fork(["-vv", "run", str(scenario), "--out", str(out), "--no-plots",
                        "--timeout", str(LIMIT)], timeout=LIMIT + 120)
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
