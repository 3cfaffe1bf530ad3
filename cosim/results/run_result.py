"""Results of a run: a structured array and metadata, written as CSV and JSON.

Columns are ``time`` and ``component.variable``; the CSV follows the FMI
cross-check format that :func:`fmpy.util.read_csv` reads back (quoted header,
comma separated, 17 significant digits so values round-trip exactly).
"""

from __future__ import annotations

import functools
import io
import pathlib
import tempfile
from dataclasses import dataclass, field

import numpy as np

from cosim.errors import CosimError
from cosim.time_format import format_time

__all__ = ["RunResult", "write_csv", "read_csv", "STATUSES", "partial_result",
           "partial_results"]

#: Possible values of :attr:`RunResult.status`: ``"terminated"`` is a normal end at
#: the time an FMU chose (FMI 2 ``fmi2Terminated``, FMI 3 ``terminateSimulation``).
#: ``"killed"``: the process died before the run ended (``kill -9``, a crash), found so
#: by a reader of its folder (:func:`cosim.results.streaming.repair_run`).
STATUSES = ("ok", "terminated", "diverged", "failed", "interrupted", "timeout", "killed")


def write_csv(path: str | pathlib.Path, data: np.ndarray) -> None:
    """Write a structured array as CSV readable by :func:`fmpy.util.read_csv`.

    Parameters
    ----------
    path : str or pathlib.Path
        The file written (overwritten).
    data : numpy.ndarray
        Structured array; its field names are the quoted header, values are written
        with 17 significant digits (round trip exact).
    """
    names = _field_names(data)
    texts = [data.dtype[n] == object for n in names]
    if any(texts):  # String / Binary columns: quoted text (cosim.components.text_signals)
        from cosim.components.text_signals import csv_field

        with open(path, "w", newline="\n", encoding="utf-8") as fh:
            fh.write(",".join(f'"{n}"' for n in names) + "\n")
            for row in data.tolist():
                fh.write(",".join(csv_field(x) if t else f"{x:.17g}"
                                  for x, t in zip(row, texts, strict=True)) + "\n")
        return
    cols = np.column_stack([data[n] for n in names]) if len(data) else np.empty((0, len(names)))
    with open(path, "w", newline="\n") as fh:
        fh.write(",".join(f'"{n}"' for n in names) + "\n")
        np.savetxt(fh, cols, delimiter=",", fmt="%.17g")


def _field_names(data: np.ndarray) -> tuple[str, ...]:
    """The field names of a structured array (a plain array is a ``TypeError``, as
    iterating its ``dtype.names``, ``None``, was)."""
    names = data.dtype.names
    if names is None:
        raise TypeError(f"a structured array was expected, not one of dtype {data.dtype}")
    return names


def read_csv(path: str | pathlib.Path, text_columns: dict[str, str] | None = None) -> np.ndarray:
    """A CSV of :func:`write_csv` back as a structured array.

    Without text columns this is :func:`fmpy.util.read_csv`.  ``fmpy.util.read_csv``
    reads every field as a number, so a CSV with String or Binary columns is read here
    with Python's :mod:`csv` (quoted fields): those columns as ``str`` (String) or
    ``bytes`` (Binary, from its hex digits), the others as float64.

    Only whole rows are read: a torn last row left by a writer killed in the middle of
    a write is first cut off the file (:func:`cosim.results.streaming.repair_csv`, with a
    one-line warning), or, when the file cannot be changed (still being written,
    read-only), left out of what is read.

    Parameters
    ----------
    path : str or pathlib.Path
        The CSV.
    text_columns : dict of str to str, optional
        Column name -> ``"String"`` or ``"Binary"`` (``result.json``'s
        ``signal_types`` may be given as is: other types are numbers).

    Returns
    -------
    numpy.ndarray
    """
    from cosim.components.text_signals import TEXT_TYPES

    from .whole_rows import repair_csv

    repair_csv(path)  # a torn last row left by a killed writer: cut off (a warning)
    whole = _whole_lines(path)
    text = {n: t for n, t in (text_columns or {}).items() if t in TEXT_TYPES}
    if not text:
        from fmpy.util import read_csv as fmpy_read_csv

        header = _header_only(path, whole)
        if header is not None:  # no rows yet (fmpy.util.read_csv needs one)
            return np.empty(0, dtype=[(n, np.float64) for n in header])
        if whole is None:
            return fmpy_read_csv(str(path))
        with tempfile.NamedTemporaryFile("wb", suffix=".csv") as tmp:
            tmp.write(whole)
            tmp.flush()
            return fmpy_read_csv(tmp.name)
    import csv

    if whole is None:
        with open(path, newline="", encoding="utf-8") as fh:
            rows = list(csv.reader(fh))
    else:
        rows = list(csv.reader(io.StringIO(whole.decode("utf-8"), newline="")))
    names = rows[0]
    dtype = np.dtype([(n, object if n in text else np.float64) for n in names])
    out = np.empty(len(rows) - 1, dtype=dtype)
    for k, n in enumerate(names):
        col = [r[k] for r in rows[1:]]
        out[n] = ([bytes.fromhex(x) for x in col] if text.get(n) == "Binary"
                  else col if n in text else [float(x) for x in col])
    return out


def _whole_lines(path: str | pathlib.Path) -> bytes | None:
    """The file's bytes up to its last newline when it does not end with one (a torn
    row that could not be cut off: the file is being written, or read-only), else
    None (read the file itself)."""
    with open(path, "rb") as fh:
        fh.seek(0, 2)
        size = fh.tell()
        if not size:
            return None
        fh.seek(size - 1)
        if fh.read(1) == b"\n":
            return None
        fh.seek(0)
        data = fh.read()
    return data[: data.rfind(b"\n") + 1]


def _header_only(path, whole: bytes | None) -> list[str] | None:
    """The column names of a CSV holding its header and no row, else None."""
    if whole is None:
        with open(path, "rb") as fh:
            head = fh.read(1 << 20)
        if head.count(b"\n") != 1 or not head.endswith(b"\n"):
            return None
        whole = head
    elif whole.count(b"\n") != 1:
        return None
    return [n.strip().strip('"') for n in whole.decode("utf-8").rstrip("\n").split(",")]


@functools.lru_cache(maxsize=1)
def _inline_figure_class() -> type:
    """A matplotlib Figure that Jupyter shows inline as PNG whatever the pyplot backend
    (made on first use: matplotlib is slow to import)."""
    from matplotlib.figure import Figure

    class InlineFigure(Figure):
        def _repr_png_(self) -> bytes:
            buf = io.BytesIO()
            self.savefig(buf, format="png")
            return buf.getvalue()

    return InlineFigure


def _pandas(what: str):
    """pandas, imported when first needed (an optional dependency)."""
    try:
        import pandas
    except ImportError:
        from cosim.errors import MissingDependency

        raise MissingDependency(what, "pandas") from None
    return pandas


@dataclass
class RunResult:
    """The outcome of one run.

    Attributes
    ----------
    data : numpy.ndarray
        Structured array with a ``time`` column and ``component.variable`` columns;
        for a failed or diverged run, the points recorded before the failure.
    metadata : dict
        Scenario, parameters, versions, wall time, status (JSON serialisable).
    status : {"ok", "terminated", "diverged", "failed", "interrupted", "timeout"}
        Outcome: ``"terminated"`` is a normal end before the stop time, at the time an
        FMU chose (``metadata["terminated_by"]``: component, time, call; the last row
        is at that time); ``interrupted``: SIGINT or SIGTERM; ``timeout``: the
        wall-clock limit.
    message : str
        Empty when ok, else what happened (component, variable, time, status).
    failure_time : float or None
        Time of the failure, divergence or termination.
    n_rows : int or None
        Rows recorded, when ``data`` holds fewer (a streamed recording too large to be
        kept in memory: ``data`` is empty, the rows are in the CSV); else ``None``.
    """

    data: np.ndarray
    metadata: dict = field(default_factory=dict)
    status: str = "ok"
    message: str = ""
    failure_time: float | None = None
    n_rows: int | None = None

    def __post_init__(self) -> None:
        if self.n_rows == len(self.data):
            self.n_rows = None

    @property
    def rows(self) -> int:
        """Rows recorded (``len(data)``, or :attr:`n_rows` when ``data`` holds fewer)."""
        return len(self.data) if self.n_rows is None else self.n_rows

    @property
    def ok(self) -> bool:
        """True if the run ended normally: it reached the stop time, or an FMU
        terminated it."""
        return self.status in ("ok", "terminated")

    @property
    def time(self) -> np.ndarray:
        """The time column."""
        return self.data["time"]

    @property
    def names(self) -> tuple[str, ...]:
        """Column names (``time`` first)."""
        return _field_names(self.data)

    def __getitem__(self, name: str) -> np.ndarray:
        """Column ``name`` (``"plant.x1"``)."""
        names = _field_names(self.data)
        if name not in names:
            raise KeyError(f"no column {name!r}; columns: {', '.join(names)}")
        return self.data[name]

    def to_numpy(self, *names: str) -> np.ndarray:
        """The columns as a 2-D float array, one column per name (default: all numeric
        columns; String / Binary columns hold texts, not numbers).

        Parameters
        ----------
        *names : str
            Column names (``"time"``, ``"plant.x"``); none: every numeric column,
            ``time`` first.

        Returns
        -------
        numpy.ndarray
            Shape ``(points, columns)``.

        Raises
        ------
        ValueError
            A named String / Binary column.
        """
        texts = [n for n in self.names if self.data.dtype[n] == object]
        bad = [n for n in names if n in texts]
        if bad:
            raise ValueError(f"{bad[0]!r} is a String / Binary column: its values are texts, "
                             f"not numbers")
        names = names or tuple(n for n in self.names if n not in texts)
        return np.column_stack([self[n].astype(float) for n in names]) if len(self.data) \
            else np.empty((0, len(names)))

    def to_dict(self) -> dict[str, np.ndarray]:
        """Column name -> 1-D array (a copy), e.g. for ``pandas.DataFrame(result.to_dict())``.

        Returns
        -------
        dict of str to numpy.ndarray
        """
        return {n: np.array(self.data[n]) for n in self.names}

    def plot(self, *signals: str, title: str = ""):
        """A figure of ``signals`` against time, one panel each (default: every column).

        Drawn by :func:`cosim.results.plotting.signal_figure`, as ``cosim run`` draws: axes
        labelled with the symbols and units of the metadata (``q6 [m]``, ``time t
        [s]``), chattering signals as a band under their moving mean.  In a Jupyter
        notebook the returned figure displays inline; elsewhere save it with
        ``fig.savefig("x.png")``.  No window is opened (no pyplot).

        Parameters
        ----------
        *signals : str
            Column names; none: every numeric column but ``time``.
        title : str
            Figure title (default: the run's title in the metadata).

        Returns
        -------
        matplotlib.figure.Figure
        """
        from .plotting import signal_figure

        signals = signals or tuple(n for n in self.names
                                   if n != "time" and self.data.dtype[n] != object)
        for s in signals:
            self[s]  # KeyError naming the columns
        label = self.metadata.get("label") or "run"
        return signal_figure({label: self}, [[s] for s in signals],
                             title=title or self.metadata.get("title", ""))

    def to_pandas(self):
        """The columns as a :class:`pandas.DataFrame` indexed by ``time``; the units
        (from the metadata) in ``df.attrs["units"]``, the status in
        ``df.attrs["status"]``.

        Returns
        -------
        pandas.DataFrame

        Raises
        ------
        cosim.errors.MissingDependency
            pandas is not installed (it is optional: ``pip install pandas``).
        """
        pd = _pandas("RunResult.to_pandas()")
        frame = pd.DataFrame({n: np.array(self.data[n]) for n in self.names if n != "time"},
                             index=pd.Index(np.array(self.time), name="time"))
        declared = self.metadata.get("signals", {})
        frame.attrs["units"] = {n: (declared.get(n) or {}).get("unit", "")
                                for n in frame.columns}
        frame.attrs["status"] = self.status
        return frame

    def to_xarray(self):
        """The columns as an :class:`xarray.Dataset` over the coordinate ``time`` [s]:
        one variable per column, with ``units``, ``long_name`` and ``symbol`` from the
        metadata's signal information; the status, message, title and label as the
        dataset's attributes (:mod:`cosim.results.datasets`).

        Returns
        -------
        xarray.Dataset

        Raises
        ------
        cosim.errors.MissingDependency
            xarray is not installed (it is optional: the ``xarray`` extra).
        """
        from cosim.results.datasets import run_dataset

        return run_dataset(self)

    def __repr__(self) -> str:
        from .display import run_text

        return run_text(self)

    def _repr_html_(self) -> str:
        """Jupyter's display: status, points, time span, each signal's unit and range."""
        from .display import run_html

        return run_html(self)

    def write(self, out_dir: str | pathlib.Path, stem: str = "result") -> pathlib.Path:
        """Write ``out_dir/<stem>.csv`` and ``out_dir/<stem>.json`` (metadata).

        Returns the CSV path.

        Raises
        ------
        cosim.results.streaming.ResultWriteError
            A file cannot be written (disk full...): a one-line user error naming it.
        """
        from cosim.atomic import atomic_path

        from .streaming import ResultWriteError, write_json_atomic

        out = pathlib.Path(out_dir)
        csv_path = out / f"{stem}.csv"
        try:
            out.mkdir(parents=True, exist_ok=True)
            with atomic_path(csv_path) as tmp:  # a symlink there is replaced, not followed
                write_csv(tmp, self.data)
        except OSError as exc:
            raise ResultWriteError(csv_path, exc) from exc
        write_json_atomic(out / f"{stem}.json", self.metadata)
        return csv_path

    def summary(self) -> str:
        """One line: status, points, time span, wall time (times to the resolution of the
        run's step, :func:`cosim.time_format.format_time`)."""
        n = len(self.data)
        step = self.metadata.get("step") if isinstance(self.metadata, dict) else None
        if n:
            text = (f"{self.status}: {n} points, t = {format_time(self.time[0], step)} .. "
                    f"{format_time(self.time[-1], step)}")
        elif self.rows:
            text = f"{self.status}: {self.rows} points (in the CSV, not kept in memory)"
        elif self.failure_time is not None:
            text = (f"{self.status} at t = {format_time(self.failure_time, step)}, the first "
                    f"point: "
                    f"nothing recorded")
        else:
            text = f"{self.status}: nothing recorded"
        wall = self.metadata.get("wall_time_s")
        if wall is not None:
            text += f", {wall:.3g} s wall"
        if self.message:
            text += f"; {self.message}"
        return text


def partial_result(exc: BaseException) -> RunResult | None:
    """The partial result a run's failure carries, as a :class:`RunResult`.

    Parameters
    ----------
    exc : BaseException
        A :class:`~cosim.errors.CosimError` (its declared
        :attr:`~cosim.errors.CosimError.result`), a
        :class:`~cosim.runtime.watchdog.RunInterrupted` (``result``), or any other
        exception (none).

    Returns
    -------
    RunResult or None
        Every row the run computed before the failure; ``None`` when ``exc`` is not a
        run's failure.
    """
    result = getattr(exc, "result", None)  # declared on both, absent on the others
    return result if isinstance(result, RunResult) else None


def partial_results(exc: BaseException) -> dict[str, RunResult]:
    """The runs a failed ``Scenario.run_all`` completed before ``exc``
    (:attr:`cosim.errors.CosimError.results`), by run name; empty for another error.

    Parameters
    ----------
    exc : BaseException
        The failure.

    Returns
    -------
    dict of str to RunResult
    """
    results = exc.results if isinstance(exc, CosimError) else {}
    return {name: r for name, r in results.items() if isinstance(r, RunResult)}
