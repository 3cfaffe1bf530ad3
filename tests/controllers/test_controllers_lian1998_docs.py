"""docs/lian1998.md: its figures exist, it cites nothing outside the repository, and the
messages it quotes are the ones the command line prints."""

from __future__ import annotations

import pathlib
import re

from cosim.cli import main as cosim_main

ROOT = pathlib.Path(__file__).resolve().parents[2]
DOC = (ROOT / "docs" / "lian1998.md").read_text()


def test_figures_referenced_exist():
    figures = re.findall(r"\]\((figures/[^)]+)\)", DOC)
    assert len(figures) >= 7
    for fig in figures:
        assert (ROOT / "docs" / fig).is_file(), fig


def test_self_contained():
    for word in ("shared/", "spec/", "papers/", ".txt"):
        assert word not in DOC, word


def test_the_quoted_mismatch_message_is_printed(capsys, tmp_path, monkeypatch):
    quoted = re.search(r"^    (cosim: error: scenarios/lian1998_fig2_4\.toml: components\.ctrl"
                       r"\.parameters\.r: .*)$", DOC, flags=re.M).group(1)
    monkeypatch.chdir(ROOT)
    code = cosim_main(["run", "scenarios/lian1998_fig2_4.toml", "--base", "--no-plots",
                       "--out", str(tmp_path), "--set", "components.plant.parameters.r=1.2"])
    assert code == 2
    assert capsys.readouterr().err.strip() == quoted


def test_the_quoted_loop_failure_is_printed(capsys, tmp_path, monkeypatch):
    quoted = re.search(r"^    (cosim: run failed: algebraic loop did not converge at t = 0 .*)$",
                       DOC, flags=re.M).group(1)
    monkeypatch.chdir(ROOT)
    code = cosim_main(["run", "scenarios/lian1998_literal.toml", "--no-plots",
                       "--out", str(tmp_path)])
    assert code == 1
    assert capsys.readouterr().err.strip() == quoted


def test_python_block_runs_and_prints_what_the_page_says(capsys, monkeypatch):
    blocks = re.findall(r"```python\n(.*?)```", DOC, flags=re.S)
    assert len(blocks) == 1
    monkeypatch.chdir(ROOT)
    exec(compile(blocks[0], "docs/lian1998.md", "exec"), {})
    out = capsys.readouterr().out
    for promised in re.findall(r"^prints `(.*?)` and\n`(.*?)`\.$", DOC, flags=re.M)[0]:
        assert promised in out
