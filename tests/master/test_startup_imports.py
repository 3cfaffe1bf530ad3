"""What loading a scenario imports: every ``cosim`` process (and every test's
subprocess) loads ``cosim.scenario``, so a heavy library imported there is paid by each
of them (scipy.stats alone costs about 0.5-1 s of CPU of start-up)."""

from __future__ import annotations

import json
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]
HEAVY = ("scipy", "matplotlib", "numba", "pandas", "xarray")


def test_loading_cosim_scenario_imports_no_scipy_matplotlib_or_numba():
    code = ("import json, sys, cosim.scenario; "
            f"print(json.dumps(sorted({{m for m in sys.modules if m.split('.')[0] in {HEAVY!r}}})))")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=600, check=True, cwd=ROOT)
    assert json.loads(run.stdout) == []


def test_loading_a_sweep_and_its_command_imports_no_scipy_matplotlib_or_numba():
    """``cosim sweep`` and the sweep API: scipy.stats (the replicates' intervals) only
    when a sweep with replicates summarizes them."""
    code = ("import json, sys; from cosim.study import load_sweep; import cosim.cli.sweep; "
            f"print(json.dumps(sorted({{m for m in sys.modules if m.split('.')[0] in {HEAVY!r}}})))")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=600, check=True, cwd=ROOT)
    assert json.loads(run.stdout) == []
