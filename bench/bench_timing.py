"""Benchmark: the CPU cost per communication step of the timing models (cosim.timing),
against the same run without them.

Run ``python bench/bench_timing.py [--stop 5.0] [--repeat 3] [--period 0.005]``.  Not a
test: the numbers depend on the machine.

The run is the Fig. 6 scenario (``scenarios/rascon2012_fig6.toml``: the TwoMassContact
plant FMU, three disturbance sources, the classical SMC), its controller sampled every
``--period`` (5 communication steps of 1 ms), on both engines: the compiled engine
(which runs the timing models from their per-sample schedules) and the interpreted one
(``simulation.compiled = false``), each case against the same engine's run without
timing models.  Cases:

- ``none``: no timing models (the baseline);
- ``on the grid``: a delay from a pmf of whole steps (1, 2, 3 ms), sampling jitter
  uniform in [0, 1.5] ms, a clock drift of 100 ppm, Bernoulli (5 %) sensor losses and
  Gilbert-Elliott actuator losses (``p_gb = 0.02``, mean burst 3): every actuation
  instant is a communication point, so the cost is the timing models' own;
- ``inside the step``: a uniform delay in [0.2, 4.8] ms: nearly every actuation instant
  falls between points and the plant's step is split there (two ``fmi2DoStep`` per
  step that holds one): the bookkeeping and the extra FMU work;
- ``shared CPU``: the controller as a task on a fixed-priority processor (execution
  time uniform in [0.5, 2] ms) with its output sent over a network (latency uniform in
  [0.1, 0.5] ms, 1 MB/s, 100-byte frames).

Measurement: ``process_time`` of ``Master.advance()`` after ``initialize()`` (the
schedules are drawn when the master is made: that time is reported separately as
"draw"), divided by the number of steps, best of ``--repeat``, after a short warm-up
run of each case (numba's caches loaded).  "ratio per plant doStep" divides the ratio by
the plant's ``doStep`` calls per communication step (a split step makes two): what the
timing models cost beyond the FMU's extra work of an exact instant.  The cases run in turn,
``--repeat`` rounds; the ratio is the median over the rounds of each round's ratio to
that round's ``none`` on the same loop (a change of the machine's load between rounds
cancels out).
"""

from __future__ import annotations

import argparse
import pathlib
import statistics
import time

import cosim

ROOT = pathlib.Path(__file__).resolve().parents[1]
SCENARIO = ROOT / "scenarios" / "rascon2012_fig6.toml"

CASES = {
    "none": None,
    "on the grid": {
        "seed": 1,
        "delay": {"distribution": "pmf", "values": [1e-3, 2e-3, 3e-3],
                  "probabilities": [0.5, 0.3, 0.2]},
        "jitter": {"distribution": "uniform", "low": 0.0, "high": 1.5e-3},
        "drift_ppm": 100.0,
        "sensor_loss": {"model": "bernoulli", "p": 0.05},
        "actuator_loss": {"model": "gilbert-elliott", "p_gb": 0.02, "mean_burst": 3.0}},
    "inside the step": {
        "seed": 1, "delay": {"distribution": "uniform", "low": 2e-4, "high": 4.8e-3}},
    "shared CPU": {
        "seed": 1, "cpu": "cpu", "priority": 1,
        "execution_time": {"distribution": "uniform", "low": 5e-4, "high": 2e-3},
        "actuator_network": "net", "frame_bytes": 100.0},
}


def scenario(case: str, stop: float, period: float, compiled: bool = False) -> cosim.Scenario:
    """The Fig. 6 scenario with the case's timing table on its controller."""
    doc = cosim.load_scenario(SCENARIO).document
    doc.pop("variants", None)
    doc.pop("plots", None)
    doc["simulation"].update(stop=stop, compiled=compiled)
    doc["components"]["ctrl"]["sample_period"] = period
    timing = CASES[case]
    if timing is not None:
        doc["components"]["ctrl"]["timing"] = timing
        doc["processors"] = {"cpu": {"policy": "fixed-priority"}}
        doc["networks"] = {"net": {"latency": {"distribution": "uniform", "low": 1e-4,
                                               "high": 5e-4}, "bandwidth": 1e6}}
    return cosim.Scenario.from_dict(doc, base_dir=SCENARIO.parent)


def measure(sc: cosim.Scenario) -> tuple[float, float, int]:
    """CPU seconds of drawing the schedules (making the master) and of stepping, and the
    number of the plant's steps split in two."""
    c0 = time.process_time()
    master = sc.build_master()
    draw = time.process_time() - c0
    master.initialize()
    stepper = master._stepper
    assert stepper is not None and stepper.interpreted is (sc.spec.options.compiled is False)
    c0 = time.process_time()
    master.advance()
    cpu = time.process_time() - c0
    master.terminate()
    assert master.result().status == "ok"
    splits = sum(int(s.event_split.sum()) for s in master.timing_schedules.values())
    return draw, cpu, splits


def main(argv: list[str] | None = None) -> None:
    """Run the cases and print the table (µs of CPU per step, ratio to ``none`` on the
    same loop)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stop", type=float, default=5.0)
    ap.add_argument("--period", type=float, default=5e-3)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    n_steps = round(args.stop / 1e-3)
    rows = []
    runs = [(c, compiled) for compiled in (True, False) for c in CASES]
    best: dict[tuple[str, bool], tuple[float, float, int]] = {}
    ratios: dict[tuple[str, bool], list[float]] = {r: [] for r in runs}
    for case, compiled in runs:           # warm-up: numba's caches loaded, FMUs built
        measure(scenario(case, 0.05, args.period, compiled))
    for _ in range(args.repeat):          # interleaved: a load change hits every case
        this_round = {}
        for case, compiled in runs:
            got = this_round[(case, compiled)] = measure(
                scenario(case, args.stop, args.period, compiled))
            prev = best.get((case, compiled))
            best[(case, compiled)] = got if prev is None or got[1] < prev[1] else prev
        for r in runs:
            ratios[r].append(this_round[r][1] / this_round[("none", r[1])][1])
    print(f"Fig. 6 run, {n_steps} steps of 1 ms, controller every {args.period * 1e3:g} ms, "
          f"best of {args.repeat} (CPU time)")
    print("| timing models | µs/step (best) | ratio to none (median; min-max) | "
          "plant doSteps per step | ratio per plant doStep | draw (ms) |")
    print("|---|---|---|---|---|---|")
    for (case, compiled), (draw, cpu, splits) in best.items():
        label = case + (" (compiled engine)" if compiled else " (interpreted engine)")
        r = ratios[(case, compiled)]
        rows.append((label, cpu / n_steps * 1e6, statistics.median(r), draw * 1e3))
        per_step = (n_steps + splits) / n_steps
        print(f"| {label} | {cpu / n_steps * 1e6:.2f} | {statistics.median(r):.3f}; "
              f"{min(r):.3f}-{max(r):.3f} | {per_step:.2f} | "
              f"{statistics.median(r) / per_step:.3f} | {draw * 1e3:.1f} |")


if __name__ == "__main__":
    main()
