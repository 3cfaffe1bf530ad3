"""Exchange semantics with mock components: exact grids, ordering, decimation."""

import itertools

import numpy as np
import pytest

from cosim.components.mock import MockComponent
from cosim.components.sources import Expression
from cosim.master import Connection, Master, MasterOptions


def chain(ordering, stop=0.01, step=1e-3):
    src = Expression("src", expression="t")
    b = MockComponent("b", a=2.0, b=1.0, input_start=0.5)
    opts = MasterOptions(start=0.0, stop=stop, step=step, ordering=ordering)
    # declared in reverse dependency order: the master must sort them
    return Master([b, src], [Connection("src", "y", "b", "u")], opts)


def test_gauss_seidel_uses_current_outputs():
    r = chain("gauss-seidel").run()
    t = r["time"]
    np.testing.assert_array_equal(r["b.y"], 2.0 * t + 1.0)  # exact: same floats


def test_jacobi_inputs_are_the_outputs_at_t_n():
    """b (y = 2u + 1, direct feedthrough) is evaluated with the input it held over the
    step before (libcosim reads outputs after the step): b.y(t_n) = 2 src(t_{n-1}) + 1;
    at t0 the start rounds replace b.u's start value 0.5 by src(t0)."""
    r = chain("jacobi").run()
    t = r["time"]
    assert r["b.y"][0] == 2.0 * t[0] + 1.0 != 2.0 * 0.5 + 1.0
    np.testing.assert_array_equal(r["b.y"][1:], 2.0 * t[:-1] + 1.0)


def test_a_one_step_lag_on_every_connection_is_delay_1():
    """The rule "jacobi" had before (every input the previous exchange's output, at
    t0 its start value) is Gauss-Seidel with delay = 1 on every connection: a ring of
    three feedthrough components against the rule written out."""
    from cosim.master.effects import EffectConfig
    from cosim.results.recording import RecordOptions

    gains = {"p": (0.5, 1.0, 0.25), "q": (-1.5, 0.2, -1.0), "r": (0.8, -0.3, 2.0)}
    ring = [("p", "q"), ("q", "r"), ("r", "p")]
    comps = [MockComponent(k, a=a, b=b, input_start=u0) for k, (a, b, u0) in gains.items()]
    conns = [Connection(s, "y", d, "u", EffectConfig(delay_steps=1)) for s, d in ring]
    opts = MasterOptions(stop=0.01, step=1e-3,
                         recording=RecordOptions(signals=("p.y", "q.y", "r.y")))
    r = Master(comps, conns, opts).run()
    u = {k: u0 for k, (_, _, u0) in gains.items()}
    rows = []
    for _ in range(11):
        y = {k: gains[k][0] * u[k] + gains[k][1] for k in gains}
        rows.append([y["p"], y["q"], y["r"]])
        u = {d: y[s] for s, d in ring}
    np.testing.assert_array_equal(np.column_stack([r["p.y"], r["q.y"], r["r.y"]]), rows)


def test_jacobi_multirate_delivers_the_latest_held_outputs():
    """Under Jacobi a component due at n gets the outputs at t_n, a source not due then
    delivering its held value: src (y = t, every 2 H) into b (y = u, every 3 H)."""
    from cosim.results.recording import RecordOptions

    H = 1e-3
    src = Expression("src", expression="t", sample_period=2 * H)
    b = MockComponent("b", a=1.0, b=0.0, sample_period=3 * H)
    opts = MasterOptions(stop=12 * H, step=H, ordering="jacobi",
                         recording=RecordOptions(signals=("src.y", "b.u", "b.y")))
    r = Master([src, b], [Connection("src", "y", "b", "u")], opts).run()
    src_y = [(n - n % 2) * H for n in range(13)]               # held between its instants
    b_u, b_y, u_held = [], [], 0.0
    for n in range(13):
        if n % 3 == 0:
            y_now = src_y[n] if n == 0 else u_held              # t0: the start rounds
            u_held = src_y[n]                                    # delivered for the step
        b_u.append(u_held)
        b_y.append(y_now)
    np.testing.assert_array_equal(r["src.y"], src_y)
    np.testing.assert_array_equal(r["b.u"], b_u)
    np.testing.assert_array_equal(r["b.y"], b_y)


@pytest.mark.parametrize("step,stop", [(1e-3, 1.0), (0.0037, 0.0037 * 271)])
def test_exact_time_grid(step, stop):
    r = chain("gauss-seidel", stop=stop, step=step).run()
    n = np.arange(len(r["time"]))
    assert len(n) == round(stop / step) + 1
    np.testing.assert_array_equal(r["time"], 0.0 + n * step)


# ---------------------------------------------------------------- multi-rate decimation
def test_decimation_call_sequence():
    H = 1e-3
    src = Expression("src", expression="t")
    fast = MockComponent("fast", a=1.0, b=0.0)
    slow = MockComponent("slow", sample_period=3 * H, a=10.0, b=1.0)
    conns = [Connection("src", "y", "fast", "u"), Connection("src", "y", "slow", "u")]
    r = Master([src, fast, slow], conns, MasterOptions(stop=10 * H, step=H)).run()
    # fast: stepped at every point but the last; slow: at n = 0, 3, 6 (n = 9 + 3 > 10);
    # each step is t_next - t_n, both points computed as n*H (fmpy's step sizes)
    assert [c[1:] for c in fast.calls if c[0] == "step"] == [
        (n * H, (n + 1) * H - n * H) for n in range(10)]
    assert [c[1:] for c in slow.calls if c[0] == "step"] == [
        (n * H, (n + 3) * H - n * H) for n in (0, 3, 6)]
    # slow samples its input only at its own instants n = 0, 3, 6, 9
    assert [c[1] for c in slow.calls if c[0] == "set_inputs"] == [(n * H,) for n in (0, 3, 6, 9)]
    # full protocol order for slow
    kinds = [c[0] for c in slow.calls]
    assert kinds[0] == "setup" and kinds[-1] == "terminate"
    assert kinds[1:4] == ["set_inputs", "evaluate", "step"]
    # its output is held between its instants
    n = np.arange(11)
    k = (n // 3) * 3
    np.testing.assert_array_equal(r["slow.y"], 10.0 * (k * H) + 1.0)
    np.testing.assert_array_equal(r["fast.y"], n * H)


def test_period_not_multiple_is_error():
    from cosim.errors import ConfigError

    slow = MockComponent("slow", sample_period=0.0025)
    with pytest.raises(ConfigError) as exc:
        Master([slow], [], MasterOptions(stop=0.01, step=1e-3))
    msg = str(exc.value)
    assert "'slow'" in msg and "0.0025" in msg and "0.001" in msg
    assert exc.value.key == "components.slow.sample_period"


# ------------------------------------------------------------- computation delay, effects
def test_computation_delay_one_sample():
    H = 1e-3
    src = Expression("src", expression="1 + t")
    ctrl = MockComponent("ctrl", sample_period=2 * H, a=2.0, b=0.0)
    r = Master([src, ctrl], [Connection("src", "y", "ctrl", "u")],
               MasterOptions(stop=10 * H, step=H), computation_delay={"ctrl": 1}).run()
    n = np.arange(11)
    k = (n // 2) * 2                      # last sample instant
    expected = np.where(k >= 2, 2.0 * (1.0 + (k - 2) * H), 0.0)  # computed at t_{k-1 sample}
    np.testing.assert_array_equal(r["ctrl.y"], expected)


def effect_run(effects, stop=0.02, expression="sin(100*t)", start=0.0):
    from cosim.master.effects import EffectConfig

    src = Expression("src", expression=expression)
    b = MockComponent("b", a=1.0, b=0.0, input_start=start)
    opts = MasterOptions(stop=stop, step=1e-3)
    return Master([src, b], [Connection("src", "y", "b", "u", EffectConfig(**effects))],
                  opts).run()


def test_delay_in_steps():
    r = effect_run({"delay_steps": 3}, start=-7.0)
    y, u = r["src.y"], r["b.y"]
    np.testing.assert_array_equal(u[:3], -7.0)        # start value until the first sample
    np.testing.assert_array_equal(u[3:], y[:-3])


@pytest.mark.parametrize("field, value, expected", [
    ("delay_steps", -1, "an integer >= 0"),
    ("delay_steps", 1.5, "an integer >= 0"),
    ("noise_std", -0.1, "a number >= 0"),
    ("noise_std", float("nan"), "a finite number"),
    ("quantization", 0.0, "a number > 0"),
    ("saturation", (1.0, -1.0), "[lo, hi] with lo <= hi"),
])
def test_invalid_effects_are_rejected_in_the_python_api(field, value, expected):
    from cosim.errors import ConfigError
    from cosim.master.effects import EffectConfig

    with pytest.raises(ConfigError) as info:
        EffectConfig(**{field: value})
    assert str(info.value).startswith(f"EffectConfig.{field}: expected {expected}")
    assert repr(value) in str(info.value)


def test_quantization_and_saturation():
    r = effect_run({"quantization": 0.25, "saturation": (-0.6, 0.55)}, stop=0.1)
    y, u = r["src.y"], r["b.y"]
    np.testing.assert_array_equal(u, np.clip(0.25 * np.round(y / 0.25), -0.6, 0.55))
    assert set(np.unique(u)) <= {-0.6, -0.5, -0.25, 0.0, 0.25, 0.5, 0.55}
    assert u.min() == -0.6 and u.max() == 0.55  # saturation active on both sides


def test_noise_is_seeded_and_deterministic():
    a = effect_run({"noise_std": 0.1, "noise_seed": 1}, stop=2.0, expression="0")
    b = effect_run({"noise_std": 0.1, "noise_seed": 1}, stop=2.0, expression="0")
    c = effect_run({"noise_std": 0.1, "noise_seed": 2}, stop=2.0, expression="0")
    np.testing.assert_array_equal(a["b.y"], b["b.y"])
    assert not np.array_equal(a["b.y"], c["b.y"])
    # the sequence is numpy's standard normal stream of that seed, one draw per point
    ref = 0.1 * np.random.default_rng(1).standard_normal(len(a["b.y"]))
    np.testing.assert_array_equal(a["b.y"], ref)


# -------------------------------------------------------------------------- recording
def test_recording_every_and_inputs():
    from cosim.results.recording import RecordOptions

    src = Expression("src", expression="3*t")
    b = MockComponent("b", a=2.0, b=0.0)
    opts = MasterOptions(stop=0.0037 * 30, step=0.0037,
                         recording=RecordOptions(signals=("b.u", "b.y"), every=4))
    r = Master([src, b], [Connection("src", "y", "b", "u")], opts).run()
    n = np.arange(0, 31, 4)
    assert r.names == ("time", "b.u", "b.y")
    np.testing.assert_array_equal(r["time"], n * 0.0037)
    np.testing.assert_array_equal(r["b.u"], 3 * (n * 0.0037))
    np.testing.assert_array_equal(r["b.y"], 2 * r["b.u"])


# ----------------------------------------------------------------------------- jitter
def test_sample_time_jitter(write_scenario):
    """Instants n_k = 5k + j_k (j_0 = 0, j_k uniform in 0..2 from the seed), variable
    step sizes, outputs held between the jittered instants."""
    import cosim

    H = 1e-3
    path = write_scenario("""
connections = ["src.y -> c.u"]
[simulation]
stop = 0.1
step = 0.001
[components.src]
source = "expression"
expression = "t"
[components.c]
class = "cosim.components.mock:MockComponent"
sample_period = 0.005
jitter = 0.002
jitter_seed = 3
""")
    master = cosim.load_scenario(path).build_master()
    r = master.run()
    c = master.components[1]
    rng = np.random.default_rng(3)
    inst = [0]
    while True:
        k = len(inst)
        nk = 5 * k + int(rng.integers(0, 3))
        if nk > 100:
            break
        inst.append(nk)
    assert [x[1] for x in c.calls if x[0] == "set_inputs"] == [(n * H,) for n in inst]
    steps = [x[1:] for x in c.calls if x[0] == "step"]
    assert steps == [(a * H, b * H - a * H) for a, b in itertools.pairwise(inst)]
    assert len({round(h / H) for _, h in steps}) > 1          # the jitter is real
    held = np.array([max(k for k in inst if k <= n) for n in range(101)])
    np.testing.assert_array_equal(r["c.y"], held * H)


def test_jitter_must_be_less_than_period():
    from cosim.errors import ConfigError

    with pytest.raises(ConfigError, match="from 0 to 4"):
        Master([MockComponent("c", sample_period=5e-3, inputs=(), outputs=("y",))], [],
               MasterOptions(stop=0.01, step=1e-3), jitter={"c": (5, 0)})


def test_inputs_set_once_per_point_when_final():
    """Gauss-Seidel sets each component's inputs once per point when they are final at
    its (last) evaluation; a component without feedthrough gets them after evaluating."""
    src = Expression("src", expression="t")
    b = MockComponent("b", a=2.0)                       # feedthrough
    c = MockComponent("c", a=1.0, feedthrough=False)    # latched (unit delay)
    conns = [Connection("src", "y", "b", "u"), Connection("b", "y", "c", "u")]
    r = Master([c, b, src], conns, MasterOptions(stop=0.005, step=1e-3)).run()
    for mock in (b, c):
        kinds = [k[0] for k in mock.calls]
        assert kinds.count("set_inputs") == 6 and kinds.count("evaluate") == 6
    assert [k[0] for k in c.calls[1:4]] == ["evaluate", "set_inputs", "step"]
    assert [k[0] for k in b.calls[1:4]] == ["set_inputs", "evaluate", "step"]
    np.testing.assert_array_equal(r["c.y"][1:], r["b.y"][:-1])   # the latch delays by H
