"""Benchmark: cost per sample of solving the controller-plant force loop (Lian & Lin 1998).

Run ``python bench/bench_loop_solve.py [--samples N] [--period H] [--repeat R]``.

The scenario ``scenarios/lian1998_fig2_4.toml`` (ConstrainedArm FMU + MotionForceSMC,
boundary-layer law, which stays bounded at every setting timed here) is run for
``N`` samples of period ``H`` (default 5000 of 1e-3 s), side by side in one process,
the cases going round robin, best of ``R``:

* **loop solved**: the master solves the algebraic loop at every sample (the
  scenario's settings: tolerance 1e-9, at most 20 iterations);
* **replay**: the same plant and controller, the plant driven by the
  torques the loop-solved run applied (two ``table`` sources, held over each sample),
  the controller fed by the plant but not feeding it: the same trajectory and the
  same kind of component calls, without the loop;

each in the compiled engine (the controller's kernel; the loop solved with a Jacobian
kept from point to point and Broyden updates) and in the interpreted engine
(``simulation.compiled = false``: the same solver run as plain Python, the
controller's own Python methods called back), after one untimed compiled run that loads
numba and the compiled code.

(The causal implementation, a loop break on ``plant.lambda -> ctrl.lambda``, has no
loop either, but diverges within a dozen samples: docs/lian1998.md, finding 2.)

Prints µs per sample (wall and CPU time of the process), the controller evaluations
per sample (the engine's own count, ``CompiledStepper.calls``: the kernel's or the
callback's), and the cost of the loop solve: (loop solved - replay) CPU per sample and
the ratio, per engine.  Not a test: numbers depend on the
machine and its load.
"""

from __future__ import annotations

import argparse
import os
import pathlib
import time
import tomllib

import cosim

SCENARIO = pathlib.Path(__file__).resolve().parents[1] / "scenarios" / "lian1998_fig2_4.toml"


def _scenario(period: float, samples: int, extra: dict) -> cosim.Scenario:
    over = {"simulation.stop": period * samples, "simulation.step": period,
            "components.ctrl.sample_period": period,
            "components.ctrl.parameters.switching": "boundary_layer",
            "recording.signals": ["ctrl.tau1", "ctrl.tau2", "plant.q2", "plant.lambda"],
            "recording.every": 1, "plots": [],
            "simulation.on_failure": "diverged"}
    over.update(extra)
    return cosim.load_scenario(SCENARIO, overrides=over)


def _replay(loop_solved: cosim.RunResult, period: float, samples: int) -> cosim.Scenario:
    """The plant driven by the recorded torques; the controller fed, not feeding."""
    doc = tomllib.loads(SCENARIO.read_text())
    doc["connections"] = [c for c in doc["connections"] if not c.startswith("ctrl.tau")]
    doc["connections"] += ["tau1.y -> plant.tau1", "tau2.y -> plant.tau2"]
    for k in (1, 2):
        doc["components"][f"tau{k}"] = {
            "source": "table", "time": loop_solved.time.tolist(),
            "values": loop_solved[f"ctrl.tau{k}"].tolist(), "interpolation": "hold"}
    doc["simulation"].update(stop=period * samples, step=period)
    doc["components"]["ctrl"]["sample_period"] = period
    doc["components"]["ctrl"]["parameters"]["switching"] = "boundary_layer"
    doc["recording"] = {"signals": ["plant.q2", "plant.lambda"]}
    doc["plots"] = []
    doc.pop("variants")
    return cosim.Scenario.from_dict(doc, base_dir=SCENARIO.parent)


def time_case(scenario: cosim.Scenario, compiled: bool) -> tuple[float, float, float, str]:
    """Return (wall s, CPU s, controller evaluations per sample, status) of one run, in
    the compiled or the interpreted engine (its own count of the evaluations)."""
    scenario = scenario.with_overrides({"simulation.compiled": compiled})
    master = scenario.build_master()
    index = next(i for i, c in enumerate(master.components) if c.name == "ctrl")
    wall, cpu = time.perf_counter(), time.process_time()
    result = master.run()
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    assert master._stepper is not None
    calls = int(master._stepper.calls[index])
    samples = max(1, round(result.time[-1] / result.metadata["step"]) + 1)
    return wall, cpu, calls / samples, result.status


def main() -> None:
    """Time the cases and print the table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=5000)
    ap.add_argument("--period", type=float, default=1e-3)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    solved = _scenario(args.period, args.samples, {})
    replay = _replay(solved.run(plots=False), args.period, args.samples)
    cases = {"loop solved, compiled": (solved, True), "replay, compiled": (replay, True),
             "loop solved, interpreted": (solved, False),
             "replay, interpreted": (replay, False)}
    time_case(solved, True)  # numba and the compiled code loaded before timing
    best: dict[str, tuple] = {}
    for _ in range(args.repeat):
        for name, (scenario, compiled) in cases.items():
            wall, cpu, evals, status = time_case(scenario, compiled)
            n = round(scenario.spec.options.n_steps) + 1
            row = (wall / n * 1e6, cpu / n * 1e6, evals, status)
            if name not in best or row[0] < best[name][0]:
                best[name] = row
    print(f"ConstrainedArm + MotionForceSMC (boundary layer), h = {args.period:g} s, "
          f"{args.samples} samples, best of {args.repeat}; load average "
          f"{os.getloadavg()[0]:.2f}")
    print(f"{'case':24s} {'us/sample':>10s} {'cpu us':>8s} {'ctrl evals':>11s}  status")
    for name, (wall, cpu, evals, status) in best.items():
        print(f"{name:24s} {wall:10.1f} {cpu:8.1f} {evals:11.2f}  {status}")
    for loop in ("compiled", "interpreted"):
        solved, floor = best[f"loop solved, {loop}"], best[f"replay, {loop}"]
        print(f"loop solve, {loop}: {solved[1] - floor[1]:.1f} us CPU per sample "
              f"({solved[1] / floor[1]:.2f} x the loop-free sample)")


if __name__ == "__main__":
    main()
