"""The SSP table of docs/master.md and docs/ssp.md against the suite: every row names a
test of tests/ssp/ that exists, every refusal docs/ssp.md lists is a message the code
raises, and the examples of docs/ssp.md are the commands and functions that exist."""

from __future__ import annotations

import pathlib
import re

import pytest

from api_docs import assert_public_names_documented
from cosim.cli import build_parser
from repo_files import defined_tests, table_rows
from ssp_systems import pack, write_loop

ROOT = pathlib.Path(__file__).parents[2]
HERE = pathlib.Path(__file__).parent


def _table(text: str, heading: str, columns: int) -> list[list[str]]:
    return [cells for cells in table_rows(text, heading)
            if len(cells) == columns and cells[0] not in ("feature", "what")]


def test_every_row_of_the_ssp_table_names_an_existing_test():
    rows = _table((ROOT / "docs" / "master.md").read_text(), "## SSP import and export", 7)
    assert len(rows) >= 15
    for row in rows:
        refs = re.findall(r"`([^`]+::[^`]+)`", row[-1])
        assert refs, f"{row[0]}: no test named"
        for ref in refs:
            file, name = ref.split("::")
            assert name in defined_tests(HERE / file), f"{row[0]}: no test {ref}"
    tools = {c for row in rows for c in row[1:-1]}
    assert "not run" in tools  # OMSimulator, said why above the table


def test_every_refusal_of_docs_ssp_is_raised_by_the_code():
    code = "\n".join(p.read_text() for p in (ROOT / "cosim" / "ssp").glob("*.py"))
    code = re.sub(r'"\s*\n\s*f?"', "", code)  # join implicitly concatenated strings
    rows = _table((ROOT / "docs" / "ssp.md").read_text(), "## Import", 2)
    assert len(rows) >= 8
    for what, message in rows:
        for part in re.findall(r"`([^`]+)`", message):
            fixed = part.split("'...'")[0].split(": ...")[0].split("...")[0].rstrip()
            assert fixed in code, f"{what}: {fixed!r} not in cosim/ssp"


def test_the_commands_of_docs_ssp_exist():
    parser = build_parser()
    for argv in (["run", "x.ssp"], ["scenario", "from-ssp", "x.ssp", "--out", "x.toml"],
                 ["export", "ssp", "x.toml", "--out", "x.ssp", "--force", "--trust"]):
        assert callable(parser.parse_args(argv).func)


def test_the_python_example_of_docs_ssp_runs(ssp_fmus, tmp_path, monkeypatch):
    ssd = write_loop(tmp_path, ssp_fmus["Lag"], ssp_fmus["Gain"])
    pack(tmp_path, ssd, tmp_path / "Loop.ssp")
    text = (ROOT / "docs" / "ssp.md").read_text()
    (code,) = re.findall(r"```python\n(.*?)```", text, re.S)
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    exec(compile(code, "docs/ssp.md", "exec"), namespace)  # noqa: S102 - our own docs
    assert namespace["scenario"].spec.options.stop == 1.0
    assert namespace["imported"].names["sub__gain"] == "sub.gain"
    report = namespace["report"]
    assert report.path.is_file() and report.left_out == []
    assert report.components == ["lag1", "sub__gain", "sub__lag2"]


SSP_MODULES = ["cosim.ssp", "cosim.ssp.read", "cosim.scenario.ssp_export", "cosim.ssp.transform",
               "cosim.ssp.xml", "cosim.ssp.units", "cosim.ssp.archive", "cosim.ssp.to_toml",
               "cosim.cli.ssp"]


@pytest.mark.parametrize("name", SSP_MODULES)
def test_public_names_documented(name):
    """The rules of tests/api_docs.py: ``__all__``, docstrings, numpydoc Parameters."""
    assert_public_names_documented(name)
