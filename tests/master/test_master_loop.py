"""The master's loop (cosim/master/loop.py): connection effects at the first point
under both orderings, the late-delivery rule, and which failures are attributed to a
component."""

import numpy as np
import pytest

from cosim.components.mock import MockComponent
from cosim.components.sources import Expression
from cosim.errors import StepFailed
from cosim.master import Connection, Master, MasterOptions
from cosim.master.effects import EffectChain, EffectConfig
from cosim.master.loops import LoopSolverOptions
from cosim.master.plan import make_plan
from cosim.results.recording import Recorder, RecordOptions

H = 1e-3
SOURCE = "0.3 - 100*t"          # 0.3, 0.2, 0.1, ... at t_n = n*H


def source(n):
    return 0.3 - 100 * (n * H)


def saturated_run(ordering, effects, start=0.26, stop=5 * H):
    src = Expression("src", expression=SOURCE)
    b = MockComponent("b", a=1.0, input_start=start)
    opts = MasterOptions(stop=stop, step=H, ordering=ordering,
                         recording=RecordOptions(signals=("src.y", "b.u")))
    return Master([src, b], [Connection("src", "y", "b", "u", EffectConfig(**effects))],
                  opts).run()


@pytest.mark.parametrize("ordering", ["gauss-seidel", "jacobi"])
def test_effects_apply_at_the_first_point_under_both_orderings(ordering):
    """With saturation [-0.2, 0.2] and a start value 0.26, both orderings deliver 0.2 at
    t0, from the source's 0.3 (under Jacobi the inputs over [t_n, t_n+1] are the
    outputs at t_n too; the start value 0.26 is replaced by the start rounds)."""
    r = saturated_run(ordering, {"saturation": (-0.2, 0.2)})
    raw = source(np.arange(6))                # the same under both orderings
    np.testing.assert_array_equal(r["b.u"], np.clip(raw, -0.2, 0.2))
    assert r["b.u"][0] == 0.2


def test_jacobi_effects_at_the_first_point_quantization_and_delay():
    # quantization 0.25 of the source's 0.3 at t0 -> 0.25
    r = saturated_run("jacobi", {"quantization": 0.25})
    assert r["b.u"][0] == 0.25
    # a delayed connection delivers the start value through the other effects too
    r = saturated_run("jacobi", {"delay_steps": 2, "saturation": (-0.2, 0.2)})
    np.testing.assert_array_equal(r["b.u"][:2], [0.2, 0.2])


def test_jacobi_noise_is_drawn_at_every_point_from_the_first():
    """One draw per communication point from the first one, as under Gauss-Seidel:
    the same noise sequence reaches the input under both orderings."""
    eff = {"noise_std": 0.1, "noise_seed": 4}
    gs = saturated_run("gauss-seidel", eff, start=0.0)
    ja = saturated_run("jacobi", eff, start=0.0)
    noise = 0.1 * np.random.default_rng(4).standard_normal(6)
    n = np.arange(6)
    np.testing.assert_array_equal(gs["b.u"], source(n) + noise)
    # under Jacobi too the inputs over [t_n, t_n+1] are the source's values at t_n
    np.testing.assert_array_equal(ja["b.u"], source(n) + noise)


# --------------------------------------------------------------- late delivery rule
def test_late_receivers_rule():
    """Who receives the final inputs after the evaluation phase: a component without
    feedthrough, a computation-delayed one, a loop member, and one fed by an output
    that is final only after its last evaluation; not a feedthrough component whose
    sources were final before it was evaluated."""
    src = Expression("src", expression="t")
    ft = MockComponent("ft", a=2.0)                          # src -> ft: final inputs
    latch = MockComponent("latch", feedthrough=False)        # no feedthrough
    delayed = MockComponent("delayed", sample_period=H)      # computation delay 1
    conns = [Connection("src", "y", "ft", "u"), Connection("ft", "y", "latch", "u"),
             Connection("src", "y", "delayed", "u")]
    comps = [src, ft, latch, delayed]
    plan = make_plan(comps, conns, MasterOptions(stop=2 * H, step=H), {"delayed": 1}, {}, {})
    assert [comps[i].name for i in plan.late_receivers] == ["latch", "delayed"]

    # an algebraic loop: both members receive their inputs late
    f1, f2 = MockComponent("f1", a=0.5), MockComponent("f2", a=0.5, b=1.0)
    ring = [Connection("f1", "y", "f2", "u"), Connection("f2", "y", "f1", "u")]
    opts = MasterOptions(stop=2 * H, step=H, loop_solver=LoopSolverOptions(enabled=True))
    assert make_plan([f1, f2], ring, opts, {}, {}, {}).late_receivers == (0, 1)


# ------------------------------------------------------------- failure attribution
class Boom(Exception):
    pass


def _raise(*args, **kwargs):
    raise Boom("master-side failure")


def two_components():
    src = Expression("src", expression="t")
    b = MockComponent("b", a=1.0)
    return [src, b], [Connection("src", "y", "b", "u")]


@pytest.mark.parametrize("target", [(Recorder, "sample_block"), (EffectChain, "get_state")],
                         ids=["recorder", "effect-chain"])
def test_a_failure_outside_component_calls_propagates_as_itself(monkeypatch, target):
    """A failure of the recorder (the engine hands it each stretch's rows) or of the
    master's own code (the engine reads the connections' effect chains) is not reported
    as the last component's failure (it was: "StepFailed: b: evaluate returned ...")."""
    comps, conns = two_components()
    conns = [Connection("src", "y", "b", "u", EffectConfig(saturation=(-1.0, 1.0)))]
    monkeypatch.setattr(*target, _raise)
    with pytest.raises(Boom, match="master-side failure"):
        Master(comps, conns, MasterOptions(stop=5 * H, step=H)).run()
    assert comps[1].calls[-1] == ("terminate",)   # the run still terminated its components


@pytest.mark.parametrize("call", ["set_inputs", "evaluate", "step"])
def test_a_component_call_failing_is_attributed_to_it(monkeypatch, call):
    comps, conns = two_components()
    monkeypatch.setattr(comps[1], call, _raise)
    with pytest.raises(StepFailed) as info:
        Master(comps, conns, MasterOptions(stop=5 * H, step=H)).run()
    e = info.value
    assert (e.component, e.call, e.status, e.time) == ("b", call, "Boom", 0.0)
    # the raising line, outside cosim (here this test file), is named in the message
    assert str(e) == (f"b: {call} raised Boom at t = 0 (test_master_loop.py:96: "
                      f'raise Boom("master-side failure")): master-side failure')
    assert len(e.result.data) == (1 if call == "step" else 0)  # t0 recorded before stepping
