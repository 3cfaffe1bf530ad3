"""Global options of the command line: ``-v`` anywhere, ``--version``."""

import argparse
import pathlib
import re
import subprocess
import sys
from importlib import metadata

import numpy
import pytest

from cosim.cli import build_parser, configure_logging, main, verbosity

ROOT = pathlib.Path(__file__).parents[2]
FIG5 = ROOT / "scenarios" / "rascon2012_fig5.toml"


@pytest.fixture(autouse=True)
def _quiet_logging_after():
    yield
    configure_logging(0)


def _leaf_commands(parser, prefix=()):
    """Every sub-command path (``("fmus", "build")``, ``("run",)``, ...)."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, sub in action.choices.items():
                yield from _leaf_commands(sub, (*prefix, name))
            return
    yield prefix


def test_every_subcommand_accepts_verbose_before_and_after():
    parser = build_parser()
    commands = list(_leaf_commands(parser))
    assert {("run",), ("info",), ("sweep",), ("fmus", "build"), ("scenario", "new"),
            ("trust",), ("plot",)} <= set(commands)
    for command in commands:
        sub = parser
        for name in command:
            sub = next(a for a in sub._actions
                       if isinstance(a, argparse._SubParsersAction)).choices[name]
        verbose = [a for a in sub._actions if "-v" in a.option_strings]
        assert len(verbose) == 1 and isinstance(verbose[0], argparse._CountAction), command
        assert "--verbose" in verbose[0].option_strings, command


def test_verbose_counts_add_up_wherever_given():
    parser = build_parser()
    assert verbosity(parser.parse_args(["run", "x.toml"])) == 0
    assert verbosity(parser.parse_args(["run", "x.toml", "-v"])) == 1
    assert verbosity(parser.parse_args(["-v", "run", "x.toml", "-v"])) == 2
    assert verbosity(parser.parse_args(["fmus", "-v", "build", "-vv"])) == 3
    assert verbosity(parser.parse_args(["-vv", "trust", "f.toml"])) == 2


def test_verbose_after_the_subcommand_shows_the_logs(tmp_path, capsys):
    code = main(["run", str(FIG5), "--out", str(tmp_path), "--set", "simulation.stop=0.01",
                 "--no-report", "-vv"])
    err = capsys.readouterr().err.splitlines()
    assert code == 0
    assert any(ln.startswith("INFO cosim.scenario: SMC: 10 steps of 0.001 s") for ln in err)
    assert any(ln.startswith("DEBUG cosim.scenario: ") for ln in err)


def test_version_prints_the_installed_versions():
    proc = subprocess.run([sys.executable, "-m", "cosim.cli", "--version"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0
    assert proc.stdout.strip() == (
        f"cosim {metadata.version('cosim-sampled')} (fmpy {metadata.version('fmpy')}, "
        f"numpy {numpy.__version__}, Python {sys.version.split()[0]})")
    assert proc.stderr == ""


def test_docs_show_the_version_line_and_verbose_anywhere():
    doc = (ROOT / "docs" / "master.md").read_text()
    shown = doc.split("`cosim --version` prints one line", 1)[1].split("`", 2)[1]
    assert re.fullmatch(r"cosim [\d.]+ \(fmpy [\d.]+, numpy [\d.]+, Python [\d.]+\)", shown)
    assert "`cosim run\n  x.toml -v` is `cosim -v run x.toml`" in doc
    parser = build_parser()
    assert verbosity(parser.parse_args(["run", "x.toml", "-v"])) == verbosity(
        parser.parse_args(["-v", "run", "x.toml"])) == 1
    readme = (ROOT / "README.md").read_text()
    assert "| `cosim --version` |" in readme and "`cosim run ... -vv`" in readme
