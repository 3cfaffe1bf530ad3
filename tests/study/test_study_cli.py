"""``cosim sweep``: arguments, outputs, one-line errors with exit code 2."""

import doctest
import importlib

import pytest

from cosim.cli import main as cosim_main
from cosim.cli import sweep as cli


def _main(argv):
    """``cosim`` itself (:func:`cosim.cli.main`): the exit code; errors go to stderr."""
    return cosim_main(argv)


def test_cosim_sweep_writes_outputs_and_summary(loop_sweep, tmp_path, capsys):
    path = loop_sweep(num=4, gains="[2.0]")
    out = tmp_path / "out"
    assert _main(["sweep", str(path), "--out", str(out), "--workers", "1"]) == 0
    line = capsys.readouterr().out.strip()
    assert line.startswith("sweep loop: 4 points (3 ok, 1 diverged, 0 failed)")
    assert f"results in {out}" in line
    for name in ("summary.csv", "critical.json", "critical.csv", "refinement.csv",
                 "sweep.json", "iae.png", "runs.log"):
        assert (out / name).is_file(), name


def test_bad_sweep_file_is_one_line_error(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('runner = "study_pointfns:integrator_loop"\n[[axis]]\nkey = "h"\nvalues = 3\n')
    assert _main(["sweep", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"cosim: error: {bad}: axis[0].values: expected a non-empty list (got 3)"]


def test_unimportable_runner(tmp_path, capsys):
    bad = tmp_path / "bad.toml"
    bad.write_text('runner = "no_such_module_xyz:f"\n[[axis]]\nkey = "h"\nvalues = [1]\n')
    assert _main(["sweep", str(bad)]) == 2
    assert "runner: cannot import the point function" in capsys.readouterr().err


def test_workers_and_scheduler_arguments(tmp_path):
    with pytest.raises(SystemExit):
        _main(["sweep", "x.toml", "--workers", "0"])
    with pytest.raises(SystemExit):
        _main(["sweep", "x.toml", "--workers", "2", "--scheduler", "tcp://h:1"])


def test_unreachable_scheduler_is_a_user_error(loop_sweep, capsys, monkeypatch):
    monkeypatch.setattr(cli, "CONNECT_TIMEOUT", 1.0)
    assert _main(["sweep", str(loop_sweep(num=2, gains="[2.0]")),
                  "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert "cannot connect to the dask scheduler" in capsys.readouterr().err


@pytest.mark.parametrize("module", ["metrics", "critical", "grid", "config", "sweep",
                                    "reasons"])
def test_docstring_examples(module):
    mod = importlib.import_module(f"cosim.study.{module}")
    failures, _ = doctest.testmod(mod, optionflags=doctest.ELLIPSIS)
    assert failures == 0


def test_public_api_is_documented():
    import cosim.study as study

    for name in study.__all__:
        obj = getattr(study, name)
        assert obj.__doc__ and obj.__doc__.strip(), name


def test_progress_bar_only_on_a_terminal_outside_ci(monkeypatch):
    import io
    import sys

    from cosim.study.progress import make_progress, progress_enabled

    class Tty(io.StringIO):
        def isatty(self):
            return True

    monkeypatch.setattr(sys, "stderr", Tty())
    monkeypatch.delenv("CI", raising=False)
    assert progress_enabled()
    monkeypatch.setenv("CI", "true")
    assert not progress_enabled()
    monkeypatch.delenv("CI")
    monkeypatch.setattr(sys, "stderr", io.StringIO())
    assert not progress_enabled()
    bar = make_progress(10, "sweep", enabled=True)
    bar.file = sys.stderr
    bar.update(3)
    bar.refresh()
    text = sys.stderr.getvalue()
    bar.close()
    assert "3/10" in text and ("run/s" in text or "s/run" in text)


def test_broken_base_scenario_is_one_error_not_failed_rows(tmp_path, capsys):
    (tmp_path / "base.toml").write_text('[simulation]\nstop = 1.0\n')
    sweep = tmp_path / "s.toml"
    sweep.write_text('base = "base.toml"\n[[axis]]\nkey = "simulation.step"\nvalues = [0.1]\n')
    assert _main(["sweep", str(sweep)]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err
    assert err.startswith(f"cosim: error: {tmp_path / 'base.toml'}: simulation.step")


def test_metrics_have_numpydoc_sections():
    import inspect

    from cosim.study import metrics

    for name in metrics.__all__:
        fn = getattr(metrics, name)
        if inspect.isfunction(fn):
            assert "Parameters\n    ----------" in fn.__doc__, name
            assert "Returns\n    -------" in fn.__doc__, name
