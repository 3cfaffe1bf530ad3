"""The sampled LTI loop of ``cosim.analysis.jump_linear_cost`` built as a scenario on the
product path, and its Monte-Carlo cost estimated by a sweep with replicates.

The scenario (written as TOML): the plant ``tests/analysis/models/StateSpace2`` (``dx/dt
= A x + B u + w``, order 1 or 2, an FMU built by the toolchain, variable communication
steps), the controller ``controllers.linear:LinearController`` (the static gain ``u =
-K x``) with a ``[components.ctrl.timing]`` table (``delay``: the input-output delay
distribution; ``actuator_loss``: Bernoulli dropouts of the output), one ``white_noise``
source per noisy state (held over the communication step).  The sweep (TOML too): the
scenario's sample period as its axis (the communication step and the noise's hold
follow it in ``[derived]``), ``[replicates]`` whose seed keys are the timing's and the
noises' seeds, and the ``quadratic_cost`` metric over the run after a warm-up.  Its
summary row gives the mean over the replicates and the confidence interval of the mean
(Student's t) at the level asked for.  ``docs/analysis.md`` ("The same loop as a
scenario") states how the two models' conventions correspond.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from cosim.study import load_sweep

HERE = Path(__file__).resolve().parent
MODEL = HERE / "models" / "StateSpace2"


@dataclass(frozen=True)
class Loop:
    """``dx = (A x + B u) dt + dw`` (``E dw dw' = diag(W) dt``), ``u = -K x`` or the
    discrete ``controller`` ``(Ac, Bc, Cc, Dc)`` (``xc+ = Ac xc + Bc y``, ``u = Cc xc +
    Dc y``), cost weights ``Q``, ``R`` (``y = x``: the whole state is measured)."""

    A: tuple
    B: tuple
    K: tuple
    W: tuple
    Q: tuple
    R: tuple
    controller: tuple | None = None

    @property
    def order(self) -> int:
        return len(self.A)

    def plant(self):
        """``(A, B, C, D)`` for the exact evaluator."""
        n = self.order
        return (np.array(self.A, float), np.array(self.B, float), np.eye(n),
                np.zeros((n, 1)))

    def gain(self) -> np.ndarray:
        """The static gain's matrix ``u = -K y``."""
        return -np.atleast_2d(np.array(self.K, float))

    def exact_controller(self) -> Any:
        """The controller for the exact evaluator: ``(Ac, Bc, Cc, Dc)`` or the gain."""
        return self.gain() if self.controller is None else self.controller

    def controller_parameters(self) -> dict:
        """The LinearController's parameters."""
        if self.controller is None:
            return {"D": self.gain().tolist()}
        return {k: [list(map(float, r)) for r in m]
                for k, m in zip("ABCD", self.controller, strict=True)}


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    if isinstance(v, (float, np.floating)):
        return repr(float(v))
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, Mapping):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml_value(x)}"
                                for k, x in v.items()) + " }"
    if isinstance(v, Sequence):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise TypeError(type(v))


def _toml_key(k: str) -> str:
    return k if k.replace("_", "").isalnum() else _toml_value(k)


def _toml(doc: Mapping[str, Any]) -> str:
    """A small TOML writer: top-level scalars, tables of scalars / inline values, and
    arrays of tables (``[[name]]``); nested tables as ``[a.b]``."""
    lines: list[str] = []

    def table(prefix: str, t: Mapping[str, Any]) -> None:
        subs = {k: v for k, v in t.items() if isinstance(v, Mapping)}
        arrays = {k: v for k, v in t.items()
                  if isinstance(v, list) and v and all(isinstance(x, Mapping) for x in v)}
        for k, v in t.items():
            if k not in subs and k not in arrays:
                lines.append(f"{_toml_key(k)} = {_toml_value(v)}")
        for k, v in subs.items():
            name = f"{prefix}.{_toml_key(k)}" if prefix else _toml_key(k)
            lines.append(f"\n[{name}]")
            table(name, v)
        for k, v in arrays.items():
            name = f"{prefix}.{_toml_key(k)}" if prefix else _toml_key(k)
            for item in v:
                lines.append(f"\n[[{name}]]")
                table(name, item)

    table("", doc)
    return "\n".join(lines) + "\n"


def loop_scenario(fmu: Path, loop: Loop, *, h: float, step: float, stop: float,
                  timing: Mapping[str, Any], divergence_limit: float = 1e3) -> dict:
    """The scenario document of ``loop`` sampled every ``h`` (communication step
    ``step``, the noise held over it), the controller's ``timing`` table as given."""
    n = loop.order
    A, B = np.zeros((2, 2)), np.zeros(2)
    A[:n, :n] = np.array(loop.A, float)
    B[:n] = np.array(loop.B, float).reshape(n)
    if n == 1:
        A[1, 1] = -1.0                  # x2 decoupled, never excited
    H = step
    states = [f"plant.x{i + 1}" for i in range(n)]
    ctrl_in = ["ctrl.y"] if n == 1 else [f"ctrl.y{i + 1}" for i in range(n)]
    conns = [{"from": s, "to": y} for s, y in zip(states, ctrl_in, strict=True)]
    conns.append({"from": "ctrl.u", "to": "plant.u"})
    noises = {}
    for i, w in enumerate(loop.W):
        if w > 0:
            noises[f"noise{i + 1}"] = {"source": "white_noise", "intensity": float(w),
                                       "hold": H, "seed": 0}
            conns.append({"from": f"noise{i + 1}.y", "to": f"plant.w{i + 1}"})
    return {
        "title": "sampled LTI loop (cosim.analysis on the product path)",
        "simulation": {"start": 0.0, "stop": stop, "step": H, "on_failure": "diverged",
                       "divergence_limit": divergence_limit},
        "components": {
            "plant": {"fmu": str(fmu), "parameters": {
                "a11": A[0, 0], "a12": A[0, 1], "a21": A[1, 0], "a22": A[1, 1],
                "b1": B[0], "b2": B[1]}},
            "ctrl": {"class": "controllers.linear:LinearController", "sample_period": h,
                     "parameters": loop.controller_parameters(),
                     "timing": {"seed": 0, **timing}},
            **noises},
        "connections": conns,
        "recording": {"signals": [*states, "ctrl.u"]},
    }


def snap_period(h: float, ticks: int, stop: float) -> float:
    """The period nearest ``h`` whose communication step ``h / ticks`` divides ``stop``
    (the rows' ``components.ctrl.sample_period`` is the one run)."""
    return float(stop * ticks / max(1, round(stop * ticks / h)))


def monte_carlo_rows(folder: Path, fmu: Path, loop: Loop, *, periods: Sequence[float],
                     ticks: int | None, stop: float, warmup: float, replicates: int, seed: int,
                     confidence: float, delay_fraction: float | tuple[float, float] | None = None,
                     dropout: float = 0.0, on_loss: str = "hold",
                     step: float | None = None) -> list[dict]:
    """Run the sweep of the loop over ``periods`` and return its summary rows.

    Parameters
    ----------
    folder : Path
        Where the scenario, the sweep file and the sweep's output are written.
    fmu : Path
        The StateSpace2 FMU.
    loop : Loop
    periods : sequence of float
        The sample periods (the sweep's axis), each moved to :func:`snap_period`.
    ticks : int or None
        Communication steps per period (the step follows the period), or None with
        ``step``.
    stop, warmup : float
        The run's length and the start of the metric's window.
    replicates, seed, confidence : int, int, float
        The sweep's ``[replicates]``: count, root seed, level of the interval.
    delay_fraction : float, (float, float) or None
        A constant delay, or the bounds of a uniform one, as fractions of the period.
    dropout : float
        Bernoulli probability of a lost output (``timing.actuator_loss``).
    on_loss : {"hold", "zero"}
        What the actuator does on a lost output.
    step : float or None
        A communication step common to every period (each a whole number of steps; the
        run's length too), instead of ``ticks``.
    """
    folder.mkdir(parents=True, exist_ok=True)
    derived: dict[str, Any] = {}
    if ticks is None:
        assert step is not None
        periods = [float(h) for h in periods]
    else:
        periods = [snap_period(h, ticks, stop) for h in periods]
        step = periods[0] / ticks
        derived["simulation.step"] = {"from": "components.ctrl.sample_period",
                                      "scale": 1.0 / ticks}
    timing: dict[str, Any] = {}
    if isinstance(delay_fraction, tuple):
        timing["delay"] = {"distribution": "uniform", "low": 0.0, "high": 0.0}
        for k, f in zip(("low", "high"), delay_fraction, strict=True):
            derived[f"components.ctrl.timing.delay.{k}"] = {
                "from": "components.ctrl.sample_period", "scale": float(f)}
    elif delay_fraction is not None:
        timing["delay"] = {"distribution": "constant", "value": 0.0}
        derived["components.ctrl.timing.delay.value"] = {
            "from": "components.ctrl.sample_period", "scale": float(delay_fraction)}
    if dropout:
        timing["actuator_loss"] = {"model": "bernoulli", "p": float(dropout),
                                   "on_loss": on_loss}
    doc = loop_scenario(fmu, loop, h=periods[0], step=step, stop=stop, timing=timing)
    noise_names = [c for c in doc["components"] if c.startswith("noise")]
    for c in noise_names:
        if ticks is not None:
            derived[f"components.{c}.hold"] = {"from": "components.ctrl.sample_period",
                                               "scale": 1.0 / ticks}
    (folder / "loop.toml").write_text(_toml(doc))
    n = loop.order
    sweep = {
        "base": "loop.toml",
        "axis": [{"key": "components.ctrl.sample_period", "values": [float(h) for h in periods]}],
        **({"derived": derived} if derived else {}),
        "replicates": {"count": replicates, "seed": seed, "confidence": confidence,
                       "seed_keys": ["components.ctrl.timing.seed",
                                     *[f"components.{c}.seed" for c in noise_names]]},
        "metric": [{"name": "J", "kind": "quadratic_cost",
                    "states": [f"plant.x{i + 1}" for i in range(n)],
                    "Q": np.atleast_2d(np.array(loop.Q, float)).tolist(),
                    "inputs": ["ctrl.u"], "R": np.atleast_2d(np.array(loop.R, float)).tolist(),
                    "window": [warmup, stop]}],
    }
    (folder / "sweep.toml").write_text(_toml(sweep))
    result = load_sweep(folder / "sweep.toml").run(folder / "out", workers=1)
    return sorted(result.rows, key=lambda r: r["components.ctrl.sample_period"])


def half_width(row: Mapping[str, Any], replicates: int, level: float) -> float:
    """The half-width of the ``level`` interval of the row's mean (Student's t with
    ``replicates - 1`` degrees of freedom, from the row's standard deviation)."""
    from scipy import stats

    return float(stats.t.ppf(0.5 + level / 2, replicates - 1) * row["J_std"]
                 / math.sqrt(replicates))
