"""The critical sample period: the largest value of an axis that meets a criterion.

The search assumes that the criterion holds for small values (fast sampling) and
stops holding as the value grows.  It has two stages:

1. **Bracketing on the grid.**  With the grid sorted ascending, the critical value
   lies between the last value of the leading run of passing values, ``lo``, and the
   first failing value after it, ``hi``.  If the smallest grid value already fails
   the result is ``status = "none"``; if every grid value passes it is
   ``status = "all"`` (the critical value is at least the largest grid value).
   Passing values beyond ``hi`` (a non-monotone criterion) are reported in the message.
2. **Bisection in log(h).**  While ``(hi - lo) / lo > rtol`` the geometric mean
   ``sqrt(lo * hi)`` is run and replaces ``lo`` (passes) or ``hi`` (fails).  With a
   ``quantum`` the candidates are rounded to integer multiples of it (e.g. so that a
   sample period stays a multiple of the communication step), with ``divisor_of = T``
   to the nearest ``T / N`` (so that it divides the stop time ``T``); the search then
   also stops when no such value is left strictly inside the interval.

The reported critical value is ``lo``, the largest value *known* to meet the
criterion, with its bracketing interval ``[lo, hi]``.

Examples
--------
>>> grid = [1e-4, 1e-3, 1e-2, 1e-1]
>>> r = find_critical_period(grid, [h < 0.0042 for h in grid], lambda h: h < 0.0042, rtol=1e-3)
>>> r.status, r.lower <= 0.0042 < r.upper, (r.upper - r.lower) / r.lower <= 1e-3
('bracketed', True, True)
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

from ..errors import ConfigError
from ..validation import Integer, Number, check_fields

__all__ = ["CriticalResult", "LogBisection", "bracket_on_grid", "find_critical_period"]


@dataclass(frozen=True)
class CriticalResult:
    """Outcome of a critical-value search.

    Attributes
    ----------
    status : {"bracketed", "none", "all"}
        ``"bracketed"``: the critical value lies in ``[lower, upper]``; ``"none"``: the
        smallest grid value fails; ``"all"``: every grid value passes.
    critical : float or None
        Largest value known to meet the criterion (``lower``; ``None`` for ``"none"``).
    lower, upper : float or None
        Bracketing interval: ``lower`` meets the criterion, ``upper`` does not.
    rtol : float
        Relative tolerance asked for, on ``(upper - lower) / lower``.
    converged : bool
        ``(upper - lower) / lower <= rtol`` or the quantum stopped the search.
    evaluations : tuple of (float, bool)
        The runs of the bisection, in order.
    message : str
        A sentence describing the outcome.
    """

    status: str
    critical: float | None
    lower: float | None
    upper: float | None
    rtol: float
    converged: bool
    evaluations: tuple[tuple[float, bool], ...] = ()
    message: str = ""

    @property
    def relative_width(self) -> float:
        """``(upper - lower) / lower``, ``nan`` when not bracketed."""
        if self.lower is None or self.upper is None:
            return math.nan
        return (self.upper - self.lower) / self.lower

    def to_dict(self) -> dict:
        """Plain-data form (for JSON)."""
        return {
            "status": self.status, "critical": self.critical, "lower": self.lower,
            "upper": self.upper, "rtol": self.rtol,
            "relative_width": _finite_or_none(self.relative_width),
            "converged": self.converged,
            "evaluations": [[v, p] for v, p in self.evaluations], "message": self.message,
        }


def _finite_or_none(x: float) -> float | None:
    return None if math.isnan(x) else x


@dataclass(frozen=True)
class _Bracket:
    status: str
    lower: float | None
    upper: float | None
    message: str

    def unrefined(self, rtol: float) -> CriticalResult:
        """The result of a ``"none"`` or ``"all"`` bracket (nothing to bisect)."""
        if self.status == "none":
            return CriticalResult("none", None, None, self.upper, rtol, False, (), self.message)
        if self.status == "all":
            return CriticalResult("all", self.lower, self.lower, None, rtol, False, (),
                                  self.message)
        raise ValueError("a bracketed grid result is refined by LogBisection")


def bracket_on_grid(values: Sequence[float], passes: Sequence[bool | None]) -> _Bracket:
    """Bracket the critical value on a grid.

    Parameters
    ----------
    values : sequence of float
        Grid values (positive, any order, no duplicates).
    passes : sequence of bool or None
        Whether each value meets the criterion; ``None`` (a failed run) counts as not.

    Returns
    -------
    bracket
        With ``status``, ``lower``, ``upper`` and ``message`` (see :class:`CriticalResult`).
    """
    if len(values) != len(passes):
        raise ValueError(f"{len(values)} values but {len(passes)} criterion results")
    if not values:
        raise ValueError("empty grid")
    pairs = sorted(zip((float(v) for v in values), (bool(p) for p in passes), strict=True))
    if any(v <= 0 for v, _ in pairs):
        raise ValueError("grid values must be positive for a search in log(h)")
    if not pairs[0][1]:
        n_pass = sum(p for _, p in pairs)
        extra = (f"; {n_pass} larger grid value(s) do meet it (non-monotone criterion)"
                 if n_pass else "")
        return _Bracket("none", None, pairs[0][0],
                        f"no grid value meets the criterion: the smallest, {pairs[0][0]:.6g}, "
                        f"fails{extra}")
    i = 0
    while i + 1 < len(pairs) and pairs[i + 1][1]:
        i += 1
    if i + 1 == len(pairs):
        return _Bracket("all", pairs[-1][0], None,
                        f"every grid value meets the criterion; the critical value is at "
                        f"least the largest, {pairs[-1][0]:.6g}")
    lo, hi = pairs[i][0], pairs[i + 1][0]
    later = [v for v, p in pairs[i + 2:] if p]
    msg = f"bracketed on the grid between {lo:.6g} (meets) and {hi:.6g} (fails)"
    if later:
        msg += ("; larger grid values meet it again (non-monotone criterion): "
                + ", ".join(f"{v:.6g}" for v in later))
    return _Bracket("bracketed", lo, hi, msg)


@dataclass
class LogBisection:
    """Bisection in ``log(h)`` of a bracket ``[lower, upper]``, driven step by step.

    Call :meth:`next_value` for the value to run (``None`` when done), then
    :meth:`update` with its outcome.  Several searches can thus advance together
    (one round of runs per step, in parallel).

    Parameters
    ----------
    lower, upper : float
        ``lower`` meets the criterion, ``upper`` does not; ``0 < lower < upper``.
    rtol : float
        Stop when ``(upper - lower) / lower <= rtol``.
    quantum : float, optional
        Round candidates to integer multiples of it.
    max_runs : int
        Most runs allowed.
    divisor_of : float, optional
        Round candidates to the nearest ``divisor_of / N`` (integer ``N``): values
        that divide ``divisor_of`` exactly, e.g. the stop time of a run whose
        communication step follows the sample period.
    """

    lower: float
    upper: float
    rtol: float = 0.01
    quantum: float | None = None
    max_runs: int = 60
    divisor_of: float | None = None
    evaluations: list[tuple[float, bool]] = field(default_factory=list)
    _quantum_stop: bool = field(default=False, init=False, repr=False)

    def __post_init__(self) -> None:
        if not 0 < self.lower < self.upper:
            raise ValueError(f"need 0 < lower < upper, got [{self.lower!r}, {self.upper!r}]")
        check_fields(self, {"rtol": Number(positive=True),
                            "quantum": Number(positive=True, optional=True),
                            "max_runs": Integer(minimum=0),
                            "divisor_of": Number(positive=True, optional=True)}, "critical")
        if self.quantum is not None and self.divisor_of is not None:
            raise ConfigError("give quantum or divisor_of, not both", key="critical")

    @property
    def converged(self) -> bool:
        """Tolerance reached, or no quantum multiple left inside the interval."""
        return (self.upper - self.lower) / self.lower <= self.rtol or self._quantum_stop

    def next_value(self) -> float | None:
        """The next value to run, or ``None`` when the search is over."""
        if self.converged or len(self.evaluations) >= self.max_runs:
            return None
        mid = math.sqrt(self.lower * self.upper)
        if self.quantum is None and self.divisor_of is None:
            return mid
        snapped = self._snap(mid)
        if snapped is None:  # (strictly inside, so never a value already run: each is a bound)
            self._quantum_stop = True
        return snapped

    def _snap(self, mid: float) -> float | None:
        """The admissible value nearest ``mid`` strictly inside the bracket, if any."""
        if self.quantum is not None:
            to_value = lambda k: k * self.quantum  # noqa: E731
            k_mid = round(mid / self.quantum)
            ka, kb = math.floor(self.lower / self.quantum), math.ceil(self.upper / self.quantum)
        else:
            divisor = self.divisor_of
            assert divisor is not None  # snapped only on a grid: a quantum or a divisor
            to_value = lambda k: divisor / k  # noqa: E731
            k_mid = round(divisor / mid)
            ka = math.floor(divisor / self.upper)
            kb = math.ceil(divisor / self.lower)
        # strictly inside, by more than rounding (values may be rounded to 12 digits)
        lo, hi = self.lower * (1 + 1e-9), self.upper * (1 - 1e-9)
        inside = lambda k: k > 0 and lo < to_value(k) < hi  # noqa: E731
        while ka <= kb and not inside(ka):  # the admissible k form the range [ka, kb]
            ka += 1
        while kb >= ka and not inside(kb):
            kb -= 1
        if ka > kb:
            return None
        return to_value(min(max(k_mid, ka), kb))

    def update(self, value: float, passed: bool | None) -> None:
        """Record that ``value`` met the criterion (``passed``) or not."""
        passed = bool(passed)
        self.evaluations.append((float(value), passed))
        if passed:
            self.lower = max(self.lower, float(value))
        else:
            self.upper = min(self.upper, float(value))

    def result(self, grid_message: str = "") -> CriticalResult:
        """The :class:`CriticalResult` of the search so far."""
        width = (self.upper - self.lower) / self.lower
        msg = f"critical value {self.lower:.6g}, bracketed in [{self.lower:.6g}, {self.upper:.6g}]"
        if (self.upper - self.lower) / self.lower <= self.rtol:
            msg += f" (relative width {width:.3g} <= rtol {self.rtol:g})"
        elif self._quantum_stop and self.quantum is not None:
            msg += f" (adjacent multiples of the quantum {self.quantum:g})"
        elif self._quantum_stop:
            msg += f" (adjacent divisors {self.divisor_of:g}/N)"
        else:
            msg += (f" (rtol {self.rtol:g} NOT reached after {len(self.evaluations)} runs: "
                    f"relative width {width:.3g})")
        if grid_message:
            msg = f"{grid_message}; {msg}"
        return CriticalResult("bracketed", self.lower, self.lower, self.upper, self.rtol,
                              self.converged, tuple(self.evaluations), msg)


def find_critical_period(values: Sequence[float], passes: Sequence[bool | None],
                         evaluate: Callable[[float], bool | None] | None = None, *,
                         rtol: float = 0.01, quantum: float | None = None,
                         max_runs: int = 60, divisor_of: float | None = None) -> CriticalResult:
    """Find the largest value meeting a criterion: grid bracketing, then log bisection.

    Parameters
    ----------
    values : sequence of float
        Grid values of the axis (e.g. sample periods).
    passes : sequence of bool or None
        Criterion outcome on each grid value (``None``: run failed, counts as not met).
    evaluate : callable, optional
        ``evaluate(h) -> bool`` runs one further point; without it only the grid
        bracket is returned.
    rtol : float
        Relative tolerance on the bracket, ``(upper - lower) / lower <= rtol``.
    quantum : float, optional
        Candidates are rounded to multiples of ``quantum``.
    max_runs : int
        Most further runs.
    divisor_of : float, optional
        Candidates are rounded to ``divisor_of / N`` (see :class:`LogBisection`).

    Returns
    -------
    CriticalResult
    """
    br = bracket_on_grid(values, passes)
    if br.status != "bracketed":
        return br.unrefined(rtol)
    assert br.lower is not None and br.upper is not None  # bracketed: both known
    search = LogBisection(br.lower, br.upper, rtol=rtol, quantum=quantum, max_runs=max_runs,
                          divisor_of=divisor_of)
    if evaluate is not None:
        while (value := search.next_value()) is not None:
            search.update(value, evaluate(value))
    return search.result(br.message)
