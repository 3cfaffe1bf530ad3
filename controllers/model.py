"""The controllers' model of the Rascon et al. (2012) two-mass plant.

The controllers carry their own copy of the plant parameters (the *model*
parameters, which may differ from the plant FMU's to study mismatch) and the smooth
contact-force model of eqs. 6-8 they are designed with.  Values and units follow
``docs/rascon2012.md`` (Section VII of the paper, cm converted to m).

Error coordinates (eq. 9, with the paper's garbled ``q3 = x1``, ``q7 = x2`` read as
velocities)::

    q1 = int q2   q2 = x1 - xd1   q3 = v1   q4 = Fd1
    q5 = int q6   q6 = x2 - xd2   q7 = v2   q8 = Fd2

and the contact deflection of eq. 7 is ``Delta = x1 + a - x2 + b + c/2``
(``= q2 - q6`` when ``xd2 = xd1 + a + b + c/2``).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable
from dataclasses import dataclass

__all__ = ["ModelParameters", "CONTACT_MODELS", "eta", "eta_slope_at_zero", "contact_force",
           "eta_coefficients", "eta_function"]

#: Names of the controller-side contact models: ``"smooth"`` is eqs. 6-8 read
#: literally (``eta = -c tanh(Delta/c)``, asymptotes ``k(Delta -/+ c)``);
#: ``"corrected"`` has the exact model's asymptotes (``eta = -(c/2) tanh(2 Delta/c)``).
CONTACT_MODELS = ("smooth", "corrected")


@dataclass(frozen=True)
class ModelParameters:
    """Physical parameters of the plant as the controller knows them (SI units).

    Attributes
    ----------
    m1, m2 : float
        Masses [kg].
    sigma01, sigma02 : float
        Viscous friction coefficients [N s/m].
    sigma11, sigma12 : float
        Dahl friction stiffnesses [N/m].
    fc1, fc2 : float
        Coulomb friction levels [N].
    a, b, c : float
        Geometry of the contact [m]; ``c`` is the width of the dead band.
    k : float
        Contact spring stiffness [N/m].
    xd2 : float
        Desired position of mass 2 [m].
    xd1 : float or None
        Desired position of mass 1 [m]; ``None`` means ``xd2 - a - b - c/2``
        (the value that makes ``Delta = q2 - q6``).
    """

    m1: float = 1.06238
    m2: float = 1.111
    sigma01: float = 7.695
    sigma02: float = 2.1141
    sigma11: float = 1.0
    sigma12: float = 1.0
    fc1: float = 1.0
    fc2: float = 1.0
    a: float = 0.14647
    b: float = 0.05151
    c: float = 0.0126
    k: float = 375.42
    xd2: float = 0.2269
    xd1: float | None = None

    @property
    def xd1_value(self) -> float:
        """Desired position of mass 1 [m] (``xd2 - a - b - c/2`` unless given)."""
        if self.xd1 is not None:
            return float(self.xd1)
        return self.xd2 - self.a - self.b - 0.5 * self.c

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        """Names of the parameters, in declaration order."""
        return tuple(f.name for f in dataclasses.fields(cls))


def eta(delta: float, c: float, model: str = "smooth") -> float:
    """Dead-zone correction of the smooth contact model (eq. 8).

    Parameters
    ----------
    delta : float
        Contact deflection ``Delta`` [m].
    c : float
        Dead-band width [m].
    model : {"smooth", "corrected"}
        ``"smooth"``: ``-c (1 - exp(-Delta/(c/2))) / (1 + exp(-Delta/(c/2)))
        = -c tanh(Delta/c)`` (eq. 8 literally); ``"corrected"``:
        ``-(c/2) tanh(2 Delta/c)``.

    Returns
    -------
    float
        ``eta(Delta)`` [m].
    """
    if model == "smooth":
        return -c * math.tanh(delta / c)
    if model == "corrected":
        return -0.5 * c * math.tanh(2.0 * delta / c)
    raise ValueError(f"unknown contact model {model!r}; expected one of {CONTACT_MODELS}")


def eta_slope_at_zero(model: str = "smooth") -> float:
    """Return ``eta'(0)``: ``-1`` for both models (the dead band cancels ``k`` locally)."""
    if model not in CONTACT_MODELS:
        raise ValueError(f"unknown contact model {model!r}; expected one of {CONTACT_MODELS}")
    return -1.0


def contact_force(delta: float, k: float, c: float, model: str = "smooth") -> float:
    """Smooth contact force ``f = k (Delta + eta(Delta))`` of eqs. 6-8 [N]."""
    return k * (delta + eta(delta, c, model))


def eta_coefficients(c: float, model: str = "smooth") -> tuple[float, float]:
    """Return ``(a, b)`` with ``eta(Delta) = a tanh(b Delta / c)``, bit for bit.

    Parameters
    ----------
    c : float
        Dead-band width [m].
    model : {"smooth", "corrected"}
        The contact model (see :func:`eta`).

    Returns
    -------
    tuple of float
        ``(-c, 1)`` for ``"smooth"``, ``(-c/2, 2)`` for ``"corrected"``: ``a * tanh(b *
        Delta / c)`` rounds exactly as :func:`eta` does (``1 * Delta`` is ``Delta``, and
        ``-0.5 * c`` is one rounding either way), so per-sample and compiled code can take
        the model as two numbers.
    """
    if model == "smooth":
        return -c, 1.0
    if model == "corrected":
        return -0.5 * c, 2.0
    raise ValueError(f"unknown contact model {model!r}; expected one of {CONTACT_MODELS}")


def eta_function(c: float, model: str = "smooth") -> Callable[[float], float]:
    """Return ``eta(Delta) = eta(Delta, c, model)`` with the model resolved once.

    Parameters
    ----------
    c : float
        Dead-band width [m].
    model : {"smooth", "corrected"}
        The contact model (see :func:`eta`).

    Returns
    -------
    callable
        ``eta(delta) -> float``, bit-identical to :func:`eta` (the same operations in
        the same order), for the controllers' per-sample path.
    """
    a, b = eta_coefficients(c, model)
    tanh = math.tanh
    if b == 1.0:
        return lambda delta: a * tanh(delta / c)
    return lambda delta: a * tanh(b * delta / c)

