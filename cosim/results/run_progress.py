"""Running a master with a progress bar on the terminal (tqdm).

:func:`run_master` is :meth:`cosim.master.Master.run` driven from outside in chunks of
:meth:`~cosim.master.Master.advance`, so that a long single run shows its progress
(steps, rate, time left) on stderr.  Quiet when stderr is not a terminal or ``CI`` is
set (:func:`cosim.results.progress_bar.progress_enabled`); the bar appears only for runs
longer than :data:`DELAY_S`.
"""

from __future__ import annotations

from cosim.results.run_result import RunResult

__all__ = ["run_master", "DELAY_S", "CHUNKS"]

#: Seconds before the bar appears.
DELAY_S = 1.0
#: Number of chunks the run is advanced in (at least 100 steps each).
CHUNKS = 200


def run_master(master, progress: bool | None = None, desc: str = "run") -> RunResult:
    """Run ``master`` to its stop time, with a progress bar when ``progress`` allows.

    Parameters
    ----------
    master : cosim.master.Master
        A master not yet initialized.
    progress : bool or None
        ``True``: show the bar, ``False``: plain :meth:`Master.run`, ``None``: show it
        on a terminal outside CI.
    desc : str
        Text before the bar (the run's label).

    Returns
    -------
    RunResult
        What :meth:`Master.run` returns.

    Raises
    ------
    StepFailed, SignalNotFinite, LoopNotConverged
        As :meth:`Master.run` (the partial result is ``exc.result``).
    """
    from .progress_bar import make_progress, progress_enabled

    on = progress_enabled() if progress is None else bool(progress)
    if not on:
        return master.run()
    total = master.options.n_steps
    chunk = max(100, total // CHUNKS)
    bar = make_progress(total, desc, enabled=True, leave=False, unit="step", delay=DELAY_S)
    try:
        master.initialize()
        while not master.finished:
            n = master.step_index
            k = min(chunk, total - n)
            master.advance(k if k > 0 else None)
            bar.update(min(master.step_index, total) - n)
    finally:
        bar.close()
        master.terminate()
    return master.result()
