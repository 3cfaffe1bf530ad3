"""Results: recording, streaming to CSV, the run result, its display, figures, the HTML
report and the progress bar.

The run result's names are importable from the package (``from cosim.results import
RunResult``), as they were from the module ``cosim.results`` before it became this
package (:mod:`cosim.results.run_result`).
"""

from .run_result import STATUSES, RunResult, read_csv, write_csv

__all__ = ["RunResult", "write_csv", "read_csv", "STATUSES"]
