"""The table "Against other tools" of docs/master.md against the suite (read with
``ast``, no test is run): every item of issue 19 has its rows; every test a cell names
exists, is collected by pytest and is not ``slow`` (so the default suite runs it); a
cell of fmpy, libcosim or ecos marked RUN names tests that do run that tool (the test,
or a module-level helper, fixture or assignment it reaches through names, imports the
tool's package); every other cell of theirs says ``not run`` or ``n/a``; OMSimulator,
not installed, is never RUN; README.md links the section.  The checker is shown to fail
on tables that break each rule."""

from __future__ import annotations

import ast
import functools
import pathlib
import re

from repo_files import table_rows

ROOT = pathlib.Path(__file__).parents[2]
HEADING = "\n## Against other tools\n"
COLUMNS = ("feature (issue 19)", "this master", "fmpy", "libcosim", "ecos", "OMSimulator")
#: The package through which a test runs each tool that is installed here.
TOOL_PACKAGES = {"fmpy": "fmpy", "libcosim": "libcosimpy", "ecos": "ecospy"}
REF = re.compile(r"`(tests/[\w/]+\.py)::(\w+)`")

#: Issue 19's items and the sub-features each asks for (its text, "What to build"):
#: every one begins exactly one row, after the item's number ("2. SSP import: ...").
ISSUE_19: dict[int, tuple[str, ...]] = {
    1: ("FMI 1.0 Co-Simulation", "FMI 1.0 Model Exchange with state and time events",
        "FMI 1.0 Real, Integer, Boolean, Enumeration and String", "FMI 1.0 termination",
        "FMI 1.0 under process isolation and in sweeps", "FMI 1.0 rollback refused",
        "the toolchain builds FMI 1.0 Co-Simulation and Model Exchange"),
    2: ("SSP import of an `.ssp` archive", "SSP import of an unpacked `.ssd`",
        "SSP import: components and connections of several FMUs",
        "SSP import: nested systems", "SSP import: linear transformation",
        "SSP import: unit conversion", "SSP import: parameter bindings to `.ssv`",
        "SSP import: inline parameter sets", "SSP import: parameter mapping",
        "SSP import: default experiment", "SSP import as a TOML scenario",
        "SSP import: validated against the SSP 1.0 XSD"),
    3: ("SSP export (`cosim export ssp`)", "SSP export runs in the other tool",
        "SSP export of Python components"),
    4: ('`ordering = "jacobi"`', "Gauss-Seidel equals libcosim",
        "the old rule (a step of lag on every connection) is `delay = 1`"),
    5: ("stiff Model Exchange: CVode", "the integrator chosen per component",
        "the Jacobian from the FMU's directional derivatives",
        "state events located by CVode"),
    6: ("an FMU shipped as C sources", "no compiler, a listed source missing"),
    7: ("FMI 3 Model Exchange with an array state",
        "FMI 3 arrays sized by a structural parameter",
        "FMI 3: inputs and outputs that are not ports", "`cosim scenario new --fmu`",
        "an FMI 3 FMU declaring `hasEventMode`"),
}


def table(text: str) -> tuple[list[str], list[list[str]]]:
    """The header and the rows (lists of cells) of the section's table."""
    cells = table_rows(text, HEADING)
    return cells[0], cells[1:]


@functools.cache
def _module(path: pathlib.Path) -> ast.Module:
    """The file's syntax tree."""
    return ast.parse(path.read_text())


IMPORTERS = {"pytest.importorskip", "importorskip", "importlib.import_module"}


def _imports(node: ast.AST, package: str) -> bool:
    """Whether ``node`` imports ``package`` (``import``, ``from ... import``,
    ``pytest.importorskip("...")``); a name or a docstring alone does not count."""
    for n in ast.walk(node):
        if isinstance(n, ast.Import) and any(a.name.split(".")[0] == package for a in n.names):
            return True
        if isinstance(n, ast.ImportFrom) and (n.module or "").split(".")[0] == package:
            return True
        if (isinstance(n, ast.Call) and ast.unparse(n.func) in IMPORTERS and n.args
                and isinstance(n.args[0], ast.Constant)
                and str(n.args[0].value).split(".")[0] == package):
            return True
    return False


def _definitions(tree: ast.Module) -> dict[str, list[ast.AST]]:
    """Module-level name -> the statements that bind it (defs, classes, imports,
    assignments; also inside a module-level ``try``)."""
    out: dict[str, list[ast.AST]] = {}

    def visit(body: list[ast.stmt]) -> None:
        for node in body:
            names: list[str] = []
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.ClassDef):
                names = [node.name]
            elif isinstance(node, ast.Import | ast.ImportFrom):
                names = [(a.asname or a.name).split(".")[0] for a in node.names]
            elif isinstance(node, ast.Assign | ast.AnnAssign):
                targets = node.targets if isinstance(node, ast.Assign) else [node.target]
                names = [n.id for t in targets for n in ast.walk(t) if isinstance(n, ast.Name)]
            elif isinstance(node, ast.Try):
                visit(node.body)
            for name in names:
                out.setdefault(name, []).append(node)

    visit(tree.body)
    return out


def _is_slow(node: ast.AST) -> bool:
    return any("mark.slow" in ast.unparse(d) for d in getattr(node, "decorator_list", []))


def reference_problem(file: str, name: str) -> str | None:
    """Why ``file::name`` is not a test the default suite collects and runs, or None."""
    path = ROOT / file
    if not path.is_file():
        return f"{file}: no such file"
    if not path.name.startswith("test_"):
        return f"{file}: not a test file (pytest collects test_*.py)"
    if not name.startswith("test"):
        return f"{file}::{name}: pytest collects functions named test*"
    tree = _module(path)
    found = _definitions(tree).get(name, [])
    functions = [n for n in found if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)]
    if not functions:
        return f"{file}::{name}: no such test function in the file"
    if len(found) > 1:
        return f"{file}::{name}: defined {len(found)} times (the last one shadows the others)"
    marks = [n for n in tree.body if isinstance(n, ast.Assign)
             and any(isinstance(t, ast.Name) and t.id == "pytestmark" for t in n.targets)]
    if _is_slow(functions[0]) or any("mark.slow" in ast.unparse(m.value) for m in marks):
        return f"{file}::{name}: marked slow (the default suite deselects it)"
    return None


@functools.cache
def runs_tool(file: str, name: str, package: str) -> bool:
    """Whether the test ``file::name`` imports ``package``: in its own body, or in a
    module-level function, fixture, import or assignment it reaches through names, also
    one imported from a module beside it (``from test_ssp_export import run_libcosim``)
    or from a helper module of ``tests/`` (``from optional_tools import import_ecospy``)."""
    todo: list[tuple[pathlib.Path, str]] = [(ROOT / file, name)]
    seen: set[tuple[pathlib.Path, str]] = set()
    while todo:
        path, wanted = todo.pop()
        if (path, wanted) in seen:
            continue
        seen.add((path, wanted))
        for node in _definitions(_module(path)).get(wanted, []):
            if _imports(node, package):
                return True
            if isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                for folder in (path.parent, ROOT / "tests"):   # both on the tests' path
                    helper = folder / f"{node.module}.py"
                    if helper.is_file():
                        todo += [(helper, a.name) for a in node.names
                                 if (a.asname or a.name) == wanted]
                        break
                continue
            used = {n.id for n in ast.walk(node) if isinstance(n, ast.Name)}
            used |= {a.arg for n in ast.walk(node) if isinstance(n, ast.arguments)
                     for a in n.args + n.kwonlyargs}       # fixtures of the same module
            todo += [(path, other) for other in used]
    return False


def problems(text: str) -> list[str]:
    """Every way the section of ``text`` breaks the rules above, one line each."""
    header, rows = table(text)
    if tuple(header) != COLUMNS:
        return [f"columns {header}, expected {list(COLUMNS)}"]
    found: list[str] = []
    labels: dict[int, list[str]] = {}
    for row in rows:
        feature = row[0]
        if len(row) != len(COLUMNS):
            found.append(f"{feature}: {len(row)} cells, expected {len(COLUMNS)}")
            continue
        number = re.match(r"(\d+)\. (.*)", feature)
        if not number or int(number.group(1)) not in ISSUE_19:
            found.append(f"{feature}: does not begin with an issue-19 item's number (1. .. 7.)")
            continue
        labels.setdefault(int(number.group(1)), []).append(number.group(2))
        own = REF.findall(row[1])
        if not own:
            found.append(f"{feature}: the cell of this master names no test")
        for tool, cell in zip(COLUMNS[2:], row[2:], strict=True):
            refs = REF.findall(cell)
            if "RUN" in cell:
                if tool not in TOOL_PACKAGES:
                    found.append(f"{feature}: {tool} is not installed here, so not RUN")
                    continue
                if not refs:
                    found.append(f"{feature}: {tool}: RUN names no test")
                for file, name in refs:
                    if reference_problem(file, name) is None and not runs_tool(
                            file, name, TOOL_PACKAGES[tool]):
                        found.append(f"{feature}: {tool}: {file}::{name} does not use "
                                     f"{TOOL_PACKAGES[tool]}")
            elif refs:
                found.append(f"{feature}: {tool}: names a test but does not say RUN")
            elif "not run" not in cell and not cell.startswith("n/a"):
                found.append(f"{feature}: {tool}: neither RUN, 'not run' nor 'n/a': {cell!r}")
            own += refs
        for file, name in own:
            why = reference_problem(file, name)
            if why:
                found.append(f"{feature}: {why}")
    for item, wanted in ISSUE_19.items():
        for label in wanted:
            matches = [x for x in labels.get(item, []) if x.startswith(label)]
            if len(matches) != 1:
                found.append(f"issue 19 item {item}: {len(matches)} rows begin with {label!r}, "
                             f"expected 1")
    return found


DOC = (ROOT / "docs" / "master.md").read_text()


def test_every_issue_19_item_has_its_rows_and_every_named_test_exists():
    _, rows = table(DOC)
    assert len(rows) >= sum(len(v) for v in ISSUE_19.values())
    assert problems(DOC) == []
    cells = [cell for row in rows for cell in row[2:5]]
    assert sum("RUN" in c for c in cells) >= 30          # most claims are run here
    assert all("RUN" not in row[5] for row in rows)      # OMSimulator: documentation only


def _edit(old: str, new: str) -> str:
    """docs/master.md with the first ``old`` of the section replaced by ``new``."""
    head, rest = DOC.split(HEADING, 1)
    section, tail = rest.split("\n## ", 1)
    assert old in section, old
    return head + HEADING + section.replace(old, new, 1) + "\n## " + tail


def _only(found: list[str], tail: str) -> None:
    assert len(found) == 1 and found[0].endswith(tail), found


def test_a_misspelt_test_name_fails():
    bad = _edit("test_fmi1_plant_in_a_sweep`", "test_fmi1_plant_in_a_swep`")
    assert problems(bad) == [
        "1. FMI 1.0 under process isolation and in sweeps: tests/conformance/"
        "test_conformance_fmi1.py::test_fmi1_plant_in_a_swep: no such test function in the file"]


def test_a_missing_file_a_helper_and_a_slow_test_fail():
    bad = _edit("`tests/master/test_exchange.py::test_a_one_step_lag_on_every_connection_is_delay_1`",
                "`tests/master/test_exchanges.py::test_a_one_step_lag_on_every_connection_is_delay_1`, "
                "`tests/interop/test_issue19_tools.py::sources_only`, "
                "`tests/master/test_kill_storm.py::test_cosim_run_killed_at_random`")
    found = problems(bad)
    assert len(found) == 3, found
    assert found[0].endswith("tests/master/test_exchanges.py: no such file")
    assert found[1].endswith("sources_only: pytest collects functions named test*")
    assert found[2].endswith("marked slow (the default suite deselects it)")


def test_a_run_cell_whose_test_does_not_run_the_tool_fails():
    bad = _edit("yes (`FMU1Slave`), the reference there: RUN "
                "`tests/conformance/test_conformance_fmi1.py::test_fmi1_co_simulation_is_bit_identical_to_fmpy`",
                "yes: RUN `tests/conformance/test_conformance_fmi1.py::test_fmi1_plant_in_a_sweep`")
    assert problems(bad) == [
        "1. FMI 1.0 Co-Simulation, bit for bit with fmpy and with the FMI 2.0 build: fmpy: "
        "tests/conformance/test_conformance_fmi1.py::test_fmi1_plant_in_a_sweep does not use fmpy"]
    libcosim = _edit("yes, the toolchain's FMI 1.0 plants bit for bit as their FMI 2.0 builds: RUN "
                     "`tests/interop/test_libcosim.py::test_fmi1_build_runs_bit_for_bit_as_the_fmi2_build`",
                     "yes: RUN `tests/interop/test_ecos.py::test_fmi1_build_runs_bit_for_bit_as_the_fmi2_build`")
    _only(problems(libcosim), "libcosim: tests/interop/test_ecos.py::"
          "test_fmi1_build_runs_bit_for_bit_as_the_fmi2_build does not use libcosimpy")


def test_a_missing_item_an_unsourced_cell_and_omsimulator_run_fail():
    section = DOC.split(HEADING, 1)[1].split("\n## ", 1)[0]
    rows_of_6 = "".join(ln + "\n" for ln in section.splitlines() if ln.startswith("| 6. "))
    found = problems(_edit(rows_of_6, ""))
    assert found == [
        "issue 19 item 6: 0 rows begin with 'an FMU shipped as C sources', expected 1",
        "issue 19 item 6: 0 rows begin with 'no compiler, a listed source missing', expected 1"]
    unsourced = _edit("| not run; its documentation does not mention building sources |", "| yes |")
    _only(problems(unsourced), "OMSimulator: neither RUN, 'not run' nor 'n/a': 'yes'")
    oms = _edit("| not run; its documentation does not mention building sources |",
                "| RUN `tests/interop/test_issue19_tools.py::test_fmpy_refuses_an_fmu_with_c_sources_only` |")
    _only(problems(oms), "OMSimulator is not installed here, so not RUN")
    unmarked = _edit("| no Model Exchange (from its documentation, not run) | not run |",
                     "| `tests/interop/test_ecos.py::test_fmi2_and_fmi3_agree` | not run |")
    _only(problems(unmarked), "ecos: names a test but does not say RUN")


def test_the_readme_links_the_section():
    """README.md links the section where it names the other tools; the anchor is the
    heading's (GitHub's slug of "Against other tools")."""
    readme = (ROOT / "README.md").read_text()
    slug = re.sub(r"[^\w\- ]", "", HEADING.strip("\n# ").lower()).replace(" ", "-")
    assert slug == "against-other-tools"
    assert readme.count(f"(docs/master.md#{slug})") >= 1
