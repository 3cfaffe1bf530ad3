"""The guard of the compiled loop's coverage: every field of ``Plan`` is consumed by the
compiled loop's set-up or declared, with a reason, in ``cosim.master.compiled.PLAN_FIELDS``
(a new plan field without compiled support fails here); and the choice of the engine
(``engine_reason``, ``callback_reason``) reads no feature of the plan, only the
settings and the components' capabilities."""

from __future__ import annotations

import dataclasses
import inspect

import pytest

from cosim.master import Connection, Master, MasterOptions
from cosim.master import compiled as compiled_module
from cosim.master.compiled import PLAN_FIELDS, CompiledStepper, callback_reason, engine_reason
from cosim.master.effects import EffectConfig
from cosim.master.loop import ExchangeSetup
from cosim.master.options import LoopSolverOptions
from cosim.master.plan import Plan
from cosim.timing import TimingConfig, TimingOptions
from cosim.timing.distributions import Uniform
from test_compiled_loop import PIKernelController
from test_compiled_loop_solver import TanhGain

pytest.importorskip("numba")


class Reading:
    """A plan whose attribute reads are noted (the fields of ``Plan`` only)."""

    def __init__(self, plan: Plan) -> None:
        object.__setattr__(self, "_plan", plan)
        object.__setattr__(self, "read", set())

    def __getattr__(self, name):
        if name in Plan.__dataclass_fields__:
            self.read.add(name)
        return getattr(self._plan, name)


def test_every_plan_field_is_declared_once():
    fields = {f.name for f in dataclasses.fields(Plan)}
    assert set(PLAN_FIELDS) == fields, (
        f"declare in cosim.master.compiled.PLAN_FIELDS: {sorted(fields - set(PLAN_FIELDS))}; "
        f"no such field: {sorted(set(PLAN_FIELDS) - fields)}")
    for name, reason in PLAN_FIELDS.items():
        assert reason is None or len(reason) > 20, name


def test_the_consumed_fields_are_read_by_the_compiled_set_up(two_mass_fmu):
    """A run with every feature (multi-rate, a computation delay, effects with noise,
    a break_loop connection, timing models, an algebraic loop) set up again on a plan that notes its
    reads: every field declared as consumed is read by ExchangeSetup and CompiledStepper."""
    from cosim.components.sources import Sine
    from cosim.fmi.fmu_component import FMUComponent

    comps = [Sine("ref", amplitude=0.1, frequency=1.0),
             FMUComponent("plant", two_mass_fmu[2]),
             PIKernelController("ctrl", sample_period=0.005),
             PIKernelController("obs", sample_period=0.002),
             TanhGain("g0", a0=-0.5), TanhGain("g1", a0=0.3, k=0.2)]
    conns = [Connection("plant", "x2", "ctrl", "x2",
                        effects=EffectConfig(noise_std=1e-3, delay_steps=2)),
             Connection("plant", "v2", "ctrl", "v2"), Connection("ref", "y", "ctrl", "r"),
             Connection("ctrl", "u", "plant", "u"),
             Connection("plant", "x2", "obs", "x2"), Connection("plant", "v2", "obs", "v2"),
             Connection("ref", "y", "obs", "r", break_loop=True),
             Connection("g0", "y", "g1", "u"), Connection("g1", "y", "g0", "u")]
    m = Master(comps, conns, MasterOptions(stop=0.05, step=0.001,
                                           loop_solver=LoopSolverOptions(enabled=True)),
               computation_delay={"obs": 1},
               timing=TimingConfig({"ctrl": TimingOptions(delay=Uniform(0.0, 0.004))}))
    m.initialize()
    assert type(m._stepper) is CompiledStepper
    plan = Reading(m._plan)
    CompiledStepper(ExchangeSetup(plan, m.components, m.options, m._stepper.state))
    consumed = {name for name, reason in PLAN_FIELDS.items() if reason is None}
    assert consumed <= plan.read, sorted(consumed - plan.read)
    m.terminate()


def test_the_engine_s_choice_reads_no_plan_feature():
    """Their sources name no attribute of the plan: the answer comes from the settings
    and the components' declared capabilities."""
    for choice in (engine_reason, callback_reason):
        source = inspect.getsource(choice)
        assert "plan" not in source.split('"""')[-1], choice.__name__
        assert getattr(compiled_module, choice.__name__) is choice
