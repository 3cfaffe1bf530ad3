"""cosim draws its figures without pyplot: importing cosim, running a scenario and
drawing run and sweep figures leave matplotlib's backend as the user (a notebook) set
it and never import pyplot; the figures still save as PNG, PDF and SVG; the command
line writes its figures with no display even when MPLBACKEND names an interactive
backend that cannot start."""

import json
import os
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).parents[2]

SCRIPT = r"""
import json, pathlib, sys
import matplotlib
matplotlib.use("svg")                         # the user's choice, before cosim is imported
import cosim, cosim.results.plotting, cosim.results.report, cosim.cli, cosim.study.plots, cosim.study.sweep
out = pathlib.Path(sys.argv[1])
scenario = cosim.load_scenario(sys.argv[2], {"simulation.stop": 0.05})
results = scenario.run_all(out)
fig = cosim.results.plotting.signal_figure({"base": results["base"]}, [["ctrl.q6"]])
for suffix in (".png", ".pdf", ".svg"):
    cosim.results.plotting.save_figure(fig, out / ("q6" + suffix))
results["base"].plot("ctrl.q6")._repr_png_()
print(json.dumps({"backend": matplotlib.get_backend(),
                  "pyplot": "matplotlib.pyplot" in sys.modules}))
"""


def _env(**extra):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    env.update(extra)
    return env


def test_importing_and_plotting_leave_the_backend_and_pyplot_alone(tmp_path):
    proc = subprocess.run([sys.executable, "-c", SCRIPT, str(tmp_path),
                           str(ROOT / "scenarios" / "rascon2012_fig5.toml")],
                          capture_output=True, text=True, env=_env(), timeout=240)
    assert proc.returncode == 0, proc.stderr
    state = json.loads(proc.stdout.strip().splitlines()[-1])
    assert state == {"backend": "svg", "pyplot": False}
    assert (tmp_path / "rascon2012_fig5.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "q6.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (tmp_path / "q6.pdf").read_bytes()[:5] == b"%PDF-"
    assert b"<svg" in (tmp_path / "q6.svg").read_bytes()[:1000]


def test_command_line_writes_figures_without_a_display(tmp_path):
    # qtagg cannot start here (no display, maybe no Qt): pyplot would fail on it
    proc = subprocess.run([sys.executable, "-c", "import sys; from cosim.cli import main; "
                           "sys.exit(main(sys.argv[1:]))", "run",
                           str(ROOT / "scenarios" / "rascon2012_fig4.toml"), "--out",
                           str(tmp_path), "--set", "simulation.stop=0.05"],
                          capture_output=True, text=True, env=_env(MPLBACKEND="qtagg"),
                          timeout=240)
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "rascon2012_fig4.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "<img" in (tmp_path / "report.html").read_text()


def test_cosim_figures_display_inline_through_ipython(tmp_path):
    from IPython.core.interactiveshell import InteractiveShell

    import cosim
    from cosim.results.plotting import signal_figure

    scenario = cosim.load_scenario(ROOT / "scenarios" / "rascon2012_fig4.toml",
                                   {"simulation.stop": 0.02})
    fig = signal_figure({"SMC": scenario.run()}, [["ctrl.q6"], ["ctrl.u"]], title="zoom")
    data, _ = InteractiveShell.instance().display_formatter.format(fig)
    assert data["image/png"][:8] == b"\x89PNG\r\n\x1a\n"
