"""The progress bar of sweeps: :mod:`cosim.results.progress_bar` (one run's bar uses it too, and
``cosim.scenario`` does not import ``cosim.study``); the same functions."""

from cosim.results.progress_bar import make_progress, progress_enabled

__all__ = ["progress_enabled", "make_progress"]
