"""Random FMI call sequences on plant FMUs, each sequence run in a worker process.

Used by ``tests/fmus/test_fmus_fuzz.py`` (bounded, seeded, a few seconds) and by the
longer campaign ``bench/fuzz_fmus.py``.

A worker process (``python fmus_fuzz.py --worker``) loads the FMUs once and runs the
sequences it is sent, one line of JSON per sequence on stdin and stdout.  The parent
(:func:`run_campaign`) gives each sequence a deadline: a worker that does not answer in
time is killed (a *hang*), one that dies is a *crash*; either way a new worker takes
over.  A call returning OK or Warning with a NaN or infinite value in its results is
counted as *NaN-with-OK*; a serialized state whose bytes were changed and that
deserializes with OK or Warning as a *wrong OK* (the state's checksum must refuse it).

A sequence is fully determined by its seed: it creates an instance (FMI 2 or 3,
Co-Simulation or Model Exchange), makes 5 to 40 calls drawn from the life-cycle
functions, get/set with ordinary, extreme and non-finite values, doStep with random
points and sizes, get/set/serialize/deserialize of FMU states (the bytes mutated at
random) and the Model Exchange functions, then frees the instance.  Only calls the
standard allows an importer to make are drawn (no freed pointers, no NULL arrays):
whatever their order, the FMU must answer with a status, not crash, hang, return a
non-finite value with OK or accept a damaged state.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import random
import select
import struct
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent

#: Values drawn for set calls and doStep arguments.
EXTREME_VALUES = (0.0, -0.0, 1.0, -1.0, 1e-300, -1e-300, 1e-12, 1e12, 1e300, -1e300,
                  1.7976931348623157e308, -1.7976931348623157e308, 5e-324, math.nan,
                  math.inf, -math.inf)
INT_VALUES = (0, 1, 2, 3, 4, -1, 2**31 - 1, -2**31)


@dataclasses.dataclass
class CampaignResult:
    """Counts of a campaign.

    Attributes
    ----------
    sequences : int
        Sequences run.
    calls : int
        FMI calls made (sequences that crashed or hung count up to their last report).
    crashes, hangs, nan_with_ok : int
        Sequences whose worker died, that did not end before the deadline, and calls
        that returned OK/Warning with a non-finite value.
    wrong_ok : int
        Deserializations of damaged states (bytes changed after serialization) that
        returned OK/Warning.
    errors : int
        Calls that returned Error/Discard/Fatal (expected for bad input; for
        information).
    harness_errors : int
        Sequences the fuzzer itself could not run (a Python exception outside the FMI
        calls): a defect of the harness, reported apart.
    examples : list of str
        The seeds and last calls of the first failures, to reproduce them.
    seconds : float
        Wall time of the campaign.
    """

    sequences: int = 0
    calls: int = 0
    crashes: int = 0
    hangs: int = 0
    nan_with_ok: int = 0
    wrong_ok: int = 0
    errors: int = 0
    harness_errors: int = 0
    examples: list = dataclasses.field(default_factory=list)
    seconds: float = 0.0

    def summary(self) -> str:
        """One line with the counts."""
        return (f"{self.sequences} sequences, {self.calls} calls: {self.crashes} crashes, "
                f"{self.hangs} hangs, {self.nan_with_ok} NaN-with-OK, "
                f"{self.wrong_ok} wrong OK "
                f"({self.errors} calls refused with Error/Discard, "
                f"{self.harness_errors} harness errors) in {self.seconds:.1f} s")


# ---------------------------------------------------------------- the worker side


class _Sequence:
    """One random call sequence on a fresh instance (worker side)."""

    def __init__(self, fmus: dict, rng: random.Random, accept_anything: bool = False):
        from fmus_driver import Driver
        self.rng = rng
        self.version = rng.choice((2, 3))
        self.kind = rng.choice(("CS", "CS", "ME"))
        self.d = Driver(fmus[self.version], kind=self.kind)
        self.reals = [v for v in self.d.md.modelVariables
                      if v.type in ("Real", "Float64") and v.name != "time"]
        self.settable = [v for v in self.d.md.modelVariables
                         if v.causality in ("parameter", "input")]
        self.states: list = []
        self.serialized: list[bytes] = []
        self.t = 0.0
        self.calls = self.errors = self.nan_ok = self.wrong_ok = 0
        self.log: list[str] = []
        self.first_failure: list[str] = []   # the last calls up to the first failure
        if accept_anything:   # self-test: an FMU that takes any bytes as a state
            self.d.deserialize = lambda data: self.d.get_state()

    # ---- helpers
    def _value(self):
        r = self.rng.random()
        if r < 0.4:
            return self.rng.uniform(-2.0, 2.0)
        if r < 0.5:
            return 10.0 ** self.rng.uniform(-320, 308) * self.rng.choice((1, -1))
        return self.rng.choice(EXTREME_VALUES)

    def _call(self, name, fn, *args, check=None):
        from fmpy.fmi1 import FMICallException
        self.calls += 1
        self.log.append(name)
        try:
            out = fn(*args)
        except FMICallException:
            self.errors += 1
            return None
        if check is not None and not all(math.isfinite(x) for x in check(out)):
            self.nan_ok += 1
            self.log.append(f"NaN-with-OK from {name}: {list(check(out))!r}")
            self.first_failure = self.first_failure or self.log[-6:]
        return out

    def _get_all(self):
        vrs = [v.valueReference for v in self.reals]
        get = self.d.fmu.getReal if self.version == 2 else self.d.fmu.getFloat64
        self._call("get(all reals)", get, vrs, check=lambda out: out)

    # ---- the calls
    def op_set(self):
        v = self.rng.choice(self.settable)
        if v.type in ("Integer", "Int32"):
            value = self.rng.choice(INT_VALUES)
            fn = self.d.fmu.setInteger if self.version == 2 else self.d.fmu.setInt32
        elif v.type == "Boolean":
            value = self.rng.random() < 0.5
            fn = self.d.fmu.setBoolean
        else:
            value = self._value()
            fn = self.d.fmu.setReal if self.version == 2 else self.d.fmu.setFloat64
        self._call(f"set {v.name} = {value!r}", fn, [v.valueReference], [value])

    def op_get(self):
        self._get_all()

    def op_init(self):
        start = self.rng.choice((0.0, 0.0, 1000.0, self._value()))
        if self.version == 2:
            tol = self.rng.choice((None, 1e-6, self._value()))
            self._call(f"setupExperiment({tol}, {start})", self.d.fmu.setupExperiment,
                       tol, start)
            self._call("enterInitializationMode", self.d.fmu.enterInitializationMode)
        else:
            tol = self.rng.choice((None, 1e-6, self._value()))
            self._call(f"enterInitializationMode({tol}, {start})",
                       self.d.fmu.enterInitializationMode, tol, start)
        if math.isfinite(start):
            self.t = start

    def op_exit_init(self):
        self._call("exitInitializationMode", self.d.fmu.exitInitializationMode)
        self._get_all()

    def op_step(self):
        if self.kind != "CS":
            return self.op_me()
        r = self.rng.random()
        h = self.rng.choice((1e-3, 0.01, 0.1, 1.0, 5e-12)) if r < 0.7 else self._value()
        tc = self.t if self.rng.random() < 0.85 else self._value()
        out = self._call(f"doStep({tc!r}, {h!r})", self.d.fmu.doStep, tc, h)
        if out is not None or self.errors == 0:
            if math.isfinite(tc + h):
                self.t = tc + h
        self._get_all()

    def op_me(self):
        import ctypes

        import numpy as np
        if self.kind != "ME":
            return self.op_step()
        f = self.d.fmu
        nx = self.d.md.numberOfContinuousStates
        buf = np.zeros(max(nx, 1))
        p = buf.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        pick = self.rng.randrange(6)
        pre = "fmi2" if self.version == 2 else "fmi3"
        if pick == 0:
            self._call("enterContinuousTimeMode", f.enterContinuousTimeMode)
        elif pick == 1:
            self._call("enterEventMode", f.enterEventMode)
        elif pick == 2:
            t = self.rng.choice((self.t + 0.01, self._value()))
            self._call(f"setTime({t!r})", f.setTime, t)
        elif pick == 3:
            buf[:] = [self._value() for _ in range(len(buf))]
            self._call(f"setContinuousStates({list(buf)!r})",
                       getattr(f, pre + "SetContinuousStates"), f.component, p, nx)
        elif pick == 4:
            name = "GetDerivatives" if self.version == 2 else "GetContinuousStateDerivatives"
            self._call(name, getattr(f, pre + name), f.component, p, nx,
                       check=lambda out: buf)
        else:
            self._call("getContinuousStates", getattr(f, pre + "GetContinuousStates"),
                       f.component, p, nx, check=lambda out: buf)

    def op_state(self):
        r = self.rng.random()
        if r < 0.35 or not self.states:
            s = self._call("getFMUstate", self.d.get_state)
            if s is not None:
                self.states.append(s)
        elif r < 0.6:
            self._call("setFMUstate", self.d.set_state, self.rng.choice(self.states))
            self._get_all()
        elif r < 0.8:
            data = self._call("serializeFMUstate", self.d.serialize,
                              self.rng.choice(self.states))
            if data is not None:
                self.serialized.append(bytes(data))
        elif self.serialized:
            original = self.rng.choice(self.serialized)
            data = bytearray(original)
            for _ in range(self.rng.randrange(4)):
                if self.rng.random() < 0.5:
                    data[self.rng.randrange(len(data))] = self.rng.randrange(256)
                else:   # an aligned double replaced by a drawn value
                    k = 8 * self.rng.randrange(len(data) // 8)
                    data[k:k + 8] = struct.pack("<d", self._value())
            changed = sum(a != b for a, b in zip(data, original, strict=True))
            s = self._call(f"deserializeFMUstate(mutated, {changed} bytes changed)",
                           self.d.deserialize, bytes(data))
            if s is not None and changed:
                self.wrong_ok += 1
                self.log.append(f"wrong OK: a state with {changed} bytes changed accepted")
                self.first_failure = self.first_failure or self.log[-6:]
            if s is not None:
                self.states.append(s)
                self._call("setFMUstate(deserialized)", self.d.set_state, s)
                self._get_all()

    def op_terminate_reset(self):
        if self.rng.random() < 0.5:
            self._call("terminate", self.d.fmu.terminate)
        else:
            self._call("reset", self.d.fmu.reset)

    def run(self, n_calls: int):
        ops = ([self.op_set] * 6 + [self.op_get] * 2 + [self.op_init] * 2 +
               [self.op_exit_init] * 2 + [self.op_step] * 6 + [self.op_me] * 3 +
               [self.op_state] * 3 + [self.op_terminate_reset])
        # most sequences start the ordinary way, so the calls reach step mode
        if self.rng.random() < 0.8:
            for _ in range(self.rng.randrange(4)):
                self.op_set()
            self.op_init()
            self.op_exit_init()
        for _ in range(n_calls):
            self.rng.choice(ops)()

    def close(self):
        for s in self.states:
            try:
                self.d.free_state(s)
            except Exception:
                pass
        self.d.close()


def _worker(fmus: dict):
    """Serve sequences: read ``{"seed": n}`` lines, answer with the counts."""
    sys.path.insert(0, str(HERE))
    # self-test of the parent's detection: "crash:<seed>" or "hang:<seed>"
    fault, _, fault_seed = os.environ.get("COSIM_FUZZ_SELFTEST", "").partition(":")
    # "accept:all": every sequence's FMU takes any bytes as a state (wrong OKs)
    accept_anything = fault == "accept" and fault_seed == "all"
    for line in sys.stdin:
        seed = json.loads(line)["seed"]
        if fault in ("crash", "hang") and int(fault_seed) == seed:
            if fault == "crash":
                os.abort()
            time.sleep(3600)
        rng = random.Random(seed)
        answer = {"seed": seed, "calls": 0, "errors": 0, "nan_ok": 0, "wrong_ok": 0,
                  "log": []}
        seq = None
        try:
            seq = _Sequence(fmus, rng, accept_anything)
            seq.run(rng.randrange(5, 41))
        except Exception as exc:   # the harness's own failure, not the FMU's
            answer["harness_error"] = f"{type(exc).__name__}: {exc}"
        finally:
            if seq is not None:
                seq.close()
                answer.update(calls=seq.calls, errors=seq.errors, nan_ok=seq.nan_ok,
                              wrong_ok=seq.wrong_ok,
                              log=seq.first_failure)
        sys.stdout.write(json.dumps(answer) + "\n")
        sys.stdout.flush()


# ---------------------------------------------------------------- the parent side


class _WorkerProcess:
    def __init__(self, fmus: dict):
        args = [sys.executable, __file__, "--worker", json.dumps({str(k): str(v)
                                                                  for k, v in fmus.items()})]
        self.proc = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.DEVNULL, text=True, bufsize=1)

    def ask(self, seed: int, timeout: float):
        """Return the answer dict, "hang" or "crash"."""
        try:
            self.proc.stdin.write(json.dumps({"seed": seed}) + "\n")
            self.proc.stdin.flush()
        except BrokenPipeError:
            return "crash"
        ready, _, _ = select.select([self.proc.stdout], [], [], timeout)
        if not ready:
            return "hang"
        line = self.proc.stdout.readline()
        if not line:
            return "crash"
        return json.loads(line)

    def kill(self):
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait()


def run_campaign(fmus: dict, sequences: int, seed: int = 0, timeout: float = 10.0,
                 first_timeout: float = 60.0, report=None,
                 report_every: int = 1000) -> CampaignResult:
    """Run ``sequences`` random call sequences in worker processes.

    Parameters
    ----------
    fmus : dict
        ``{2: path, 3: path}``: the FMI 2 and FMI 3 builds of one model.
    sequences : int
        How many sequences; sequence ``i`` uses the seed ``seed * 1_000_003 + i``.
    seed : int
        Seed of the campaign.
    timeout : float
        Seconds a sequence may take before it counts as a hang.
    first_timeout : float
        Seconds for the first sequence of a new worker (it imports fmpy and loads the
        FMUs).
    report : callable, optional
        Called with the :class:`CampaignResult` so far every ``report_every``
        sequences (progress of a long campaign).
    report_every : int
        See ``report``.

    Returns
    -------
    CampaignResult
    """
    result = CampaignResult()
    t0 = time.monotonic()
    worker, fresh = None, True
    try:
        for i in range(sequences):
            s = seed * 1_000_003 + i
            if worker is None:
                worker, fresh = _WorkerProcess(fmus), True
            answer = worker.ask(s, first_timeout if fresh else timeout)
            fresh = False
            result.sequences += 1
            if report is not None and result.sequences % report_every == 0:
                result.seconds = time.monotonic() - t0
                report(result)
            if isinstance(answer, dict):
                result.calls += answer["calls"]
                result.errors += answer["errors"]
                result.nan_with_ok += answer["nan_ok"]
                result.wrong_ok += answer["wrong_ok"]
                if answer["nan_ok"] and len(result.examples) < 5:
                    result.examples.append(f"seed {s}: NaN-with-OK: {answer['log']}")
                elif answer["wrong_ok"] and len(result.examples) < 5:
                    result.examples.append(f"seed {s}: wrong OK: {answer['log']}")
                if "harness_error" in answer:
                    result.harness_errors += 1
                    if len(result.examples) < 5:
                        result.examples.append(f"seed {s}: {answer['harness_error']}")
                continue
            if answer == "hang":
                result.hangs += 1
            else:
                result.crashes += 1
            if len(result.examples) < 5:
                result.examples.append(f"seed {s}: {answer}")
            worker.kill()
            worker = None
    finally:
        if worker is not None:
            worker.proc.stdin.close()
            worker.kill()
    result.seconds = time.monotonic() - t0
    return result


def replay(fmus: dict, seed: int) -> list[str]:
    """Run the sequence of ``seed`` in this process and return its calls (debugging).

    Parameters
    ----------
    fmus : dict
        ``{2: path, 3: path}``.
    seed : int
        The sequence's seed (as printed in :attr:`CampaignResult.examples`).

    Returns
    -------
    list of str
        The calls made, in order.
    """
    sys.path.insert(0, str(HERE))
    rng = random.Random(seed)
    seq = _Sequence(fmus, rng)
    try:
        seq.run(rng.randrange(5, 41))
    finally:
        seq.close()
    return seq.log


if __name__ == "__main__":
    if len(sys.argv) == 3 and sys.argv[1] == "--worker":
        os.environ.setdefault("PYTHONFAULTHANDLER", "0")
        _worker({int(k): v for k, v in json.loads(sys.argv[2]).items()})
