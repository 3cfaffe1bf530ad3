"""The reference of the interoperability tests: fmpy's low-level FMU2Slave/FMU3Slave
stepped by hand on a given list of communication points.

Each tool computes its communication points in its own arithmetic, and the FMU adopts
the ``currentCommunicationPoint`` it is given, so a bit-for-bit comparison must feed the
reference exactly the same ``(t_k, h_k)`` pairs as the tool did:

- libcosim counts time in integer nanoseconds and converts at each call:
  ``t_k = (k * H_ns) / 1e9`` and ``h_k = t_{k+1} - t_k`` (:func:`libcosim_grid`);
- ecos accumulates ``t_{k+1} = t_k + H`` in double and passes ``h_k = H``
  (:func:`ecos_grid`);
- fmpy's own habit, ``t_k = k * H``, ``h_k = H`` (:func:`multiplied_grid`).
"""

from __future__ import annotations

import dataclasses
import shutil
import tempfile
from collections.abc import Callable

import fmpy
import numpy as np
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

__all__ = ["OUTPUTS", "PLANTS", "Plant", "fmpy_outputs", "input_u", "input_tau",
           "libcosim_grid", "ecos_grid", "multiplied_grid"]

#: outputs of the TwoMassContact plant, in this order in every array of the tests
OUTPUTS = ("x1", "x2", "v1", "v2", "Fd1", "Fd2", "f", "delta")


def input_u(t: np.ndarray) -> np.ndarray:
    """Control force [N] held over each step: ``3 sin(2 t_k) + 2`` (drives the masses
    into contact within 2 s, so contact events lie inside the compared steps)."""
    return 3.0 * np.sin(2.0 * t) + 2.0


def input_tau(t: np.ndarray) -> np.ndarray:
    """ConstrainedArm joint forces [N] held over each step, ``(len(t), 2)``:
    tau1 = 25 + 3 sin(2 t_k) (above the weight 19.62 N), tau2 = 2 cos(t_k)."""
    return np.column_stack([25.0 + 3.0 * np.sin(2.0 * t), 2.0 * np.cos(t)])


@dataclasses.dataclass(frozen=True)
class Plant:
    """A plant FMU of the interoperability tests and how to drive it.

    Attributes
    ----------
    fixture : str
        Session fixture giving ``{2: path, 3: path}``.
    inputs : tuple of str
        Real inputs set before each step, in the column order of ``signal``.
    outputs : tuple of str
        Outputs compared, in this order in every array.
    signal : callable
        ``t (n,) -> (n, len(inputs))`` input values held over step ``k``.
    moving : str
        An output that must vary by more than ``min_range`` (the test exercises it).
    min_range : float
        See ``moving``.
    start_values : dict
        Real (``float``) and Integer (``int``) start values that change the outputs.
    """

    fixture: str
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    signal: Callable[[np.ndarray], np.ndarray]
    moving: str
    min_range: float
    start_values: dict

    def u(self, t: np.ndarray) -> np.ndarray:
        """The inputs on the grid ``t``, ``(len(t), len(inputs))``."""
        return np.asarray(self.signal(t), dtype=float).reshape(len(t), len(self.inputs))


#: the plants, by model name: TwoMassContact (contact force must act), ConstrainedArm
#: (the constraint force lambda, a direct feedthrough of the torques, must vary)
PLANTS = {
    "TwoMassContact": Plant("two_mass_fmu", ("u",), OUTPUTS, input_u, "f", 1.0,
                            {"contact_model": 3, "w1": 0.3, "m2": 1.3}),
    "ConstrainedArm": Plant("arm_fmu", ("tau1", "tau2"),
                            ("q1", "q2", "dq1", "dq2", "lambda"), input_tau, "lambda", 1.0,
                            {"m2": 1.3, "r": 1.2, "q2_0": -0.2}),
}


def libcosim_grid(n: int, step_ns: int) -> tuple[np.ndarray, np.ndarray]:
    """``(t, h)`` of libcosim's fixed-step algorithm: integer nanoseconds converted to
    seconds per call, and the step as the difference of two converted time points."""
    t = np.array([k * step_ns / 1e9 for k in range(n + 1)])
    return t[:-1], np.diff(t)


def ecos_grid(n: int, step: float) -> tuple[np.ndarray, np.ndarray]:
    """``(t, h)`` of ecos's fixed-step algorithm: time accumulated in double."""
    t = np.empty(n)
    acc = 0.0
    for k in range(n):
        t[k] = acc
        acc += step
    return t, np.full(n, step)


def multiplied_grid(n: int, step: float) -> tuple[np.ndarray, np.ndarray]:
    """``(t, h)`` with ``t_k = k * step`` (fmpy.simulate_fmu's habit)."""
    return np.arange(n) * step, np.full(n, step)


def fmpy_outputs(fmu_path, t: np.ndarray, h: np.ndarray, u: np.ndarray,
                 start_values: dict[str, float | int] | None = None,
                 inputs: tuple[str, ...] = ("u",),
                 outputs: tuple[str, ...] = OUTPUTS) -> np.ndarray:
    """Outputs after each of the steps ``doStep(t[k], h[k])`` with inputs ``u[k]``.

    Parameters
    ----------
    fmu_path : path-like
        A Co-Simulation FMU (FMI 2.0 or 3.0) with the Real ``inputs`` and ``outputs``.
    t, h : numpy.ndarray
        Communication points and step sizes, one per step.
    u : numpy.ndarray
        Values of the inputs set before each step: ``(len(t),)`` for one input,
        ``(len(t), len(inputs))`` in general.
    start_values : dict, optional
        Real (``float``) or Integer (``int``) start values set before initialization.
    inputs : tuple of str
        Names of the inputs (default TwoMassContact's ``u``).
    outputs : tuple of str
        Names of the outputs read after each step (default :data:`OUTPUTS`).

    Returns
    -------
    numpy.ndarray
        ``(len(t), len(outputs))``: row ``k`` holds the outputs at ``t[k] + h[k]``.
    """
    u = np.asarray(u, dtype=float).reshape(len(t), len(inputs))
    md = fmpy.read_model_description(str(fmu_path))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    unzipdir = tempfile.mkdtemp(prefix="interop-ref-")
    try:
        fmpy.extract(str(fmu_path), unzipdir)
        args = dict(guid=md.guid, unzipDirectory=unzipdir,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="plant")
        v3 = md.fmiVersion.startswith("3")
        fmu = FMU3Slave(**args) if v3 else FMU2Slave(**args)
        fmu.instantiate()
        set_real = fmu.setFloat64 if v3 else fmu.setReal
        get_real = fmu.getFloat64 if v3 else fmu.getReal
        set_int = fmu.setInt32 if v3 else fmu.setInteger
        if not v3:
            fmu.setupExperiment(startTime=float(t[0]))
        for name, value in (start_values or {}).items():
            (set_int if isinstance(value, int) else set_real)([vr[name]], [value])
        if v3:
            fmu.enterInitializationMode(startTime=float(t[0]))
        else:
            fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        in_vrs = [vr[n] for n in inputs]
        out_vrs = [vr[n] for n in outputs]
        rows = np.empty((len(t), len(outputs)))
        for k in range(len(t)):
            set_real(in_vrs, [float(x) for x in u[k]])
            fmu.doStep(float(t[k]), float(h[k]))
            rows[k] = get_real(out_vrs)
        fmu.terminate()
        fmu.freeInstance()
        return rows
    finally:
        shutil.rmtree(unzipdir, ignore_errors=True)
