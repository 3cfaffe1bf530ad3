"""The checks of pyproject.toml that `.ci/run` runs before the tests (docs/architecture.md,
"Checks"): ruff, mypy and the import layers (import-linter), and the layering they keep:
fmus imports no cosim, cosim imports no controllers, each with compatible re-exports."""

import importlib
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import traceback

import pytest

from forked_cli import wait_or_kill

ROOT = pathlib.Path(__file__).resolve().parents[2]
PACKAGES = ("cosim", "controllers", "fmus")


def _tool(name: str) -> str:
    path = shutil.which(name)
    if path is None:
        pytest.skip(f"{name} is not installed (pip install -e .[test])")
    return path


def _env(pythonpath: pathlib.Path) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(pythonpath)}


def test_ci_runs_ruff_mypy_and_the_import_layers_before_the_tests():
    lines = [ln.strip() for ln in (ROOT / ".ci" / "run").read_text().splitlines()
             if ln.strip() and not ln.lstrip().startswith("#")]
    install = next(i for i, ln in enumerate(lines) if "pip install -e" in ln)
    tests = next(i for i, ln in enumerate(lines) if ln.endswith("python -m pytest"))
    checks = lines[install + 1:tests]
    assert checks == ["ruff check .", "mypy", "lint-imports"], checks


def test_the_checks_tools_are_in_the_test_extra():
    import tomllib

    test_extra = tomllib.loads((ROOT / "pyproject.toml").read_text())[
        "project"]["optional-dependencies"]["test"]
    names = {d.split(">")[0].split("=")[0].split("[")[0].strip() for d in test_extra}
    assert {"ruff", "mypy", "import-linter"} <= names


def test_no_module_is_excluded_from_the_checks():
    """docs/architecture.md, "Checks": no per-file ruff exclusion, no mypy override
    that ignores a module's errors; the only overrides are the libraries without type
    information (ignore_missing_imports)."""
    import tomllib

    tool = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]
    assert "per-file-ignores" not in tool["ruff"]["lint"]
    assert "extend-per-file-ignores" not in tool["ruff"]["lint"]
    overrides = tool["mypy"].get("overrides", [])
    libraries = [o for o in overrides if "ignore_missing_imports" in o]
    assert [sorted(o) for o in libraries] == [["ignore_missing_imports", "module"]]
    assert not any(m.startswith(PACKAGES) for m in libraries[0]["module"])
    assert "ignore_errors" not in tool["mypy"]
    # the other override only tightens: the flags of mypy --strict, all on
    strict = [o for o in overrides if o not in libraries]
    assert len(strict) == 1
    flags = {k: v for k, v in strict[0].items() if k != "module"}
    assert set(flags) == STRICT_FLAGS and all(v is True for v in flags.values())


#: The flags of ``mypy --strict`` that a per-module override can set.
STRICT_FLAGS = {"disallow_untyped_defs", "disallow_incomplete_defs", "disallow_untyped_calls",
                "disallow_untyped_decorators", "disallow_any_generics",
                "disallow_subclassing_any", "check_untyped_defs", "warn_return_any",
                "no_implicit_reexport", "strict_equality", "extra_checks"}


def test_the_protocol_and_every_engine_module_are_checked_strictly():
    """docs/architecture.md, "Checks": strict on the component protocol and on every
    module of cosim.master but the numba kernels (compiled_points)."""
    import tomllib

    overrides = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["mypy"]["overrides"]
    strict = next(o for o in overrides if "disallow_untyped_defs" in o)
    engine = {"cosim.master"} | {f"cosim.master.{p.stem}"
                                 for p in (ROOT / "cosim" / "master").glob("*.py")
                                 if p.stem != "__init__"}
    assert set(strict["module"]) == (engine - {"cosim.master.compiled_points"}) | {
        "cosim.components.protocol", "cosim.components.component"}


def test_ruff_finds_nothing():
    run = subprocess.run([_tool("ruff"), "check", "--no-cache", "."], cwd=ROOT,
                         capture_output=True, text=True, timeout=600)
    assert run.returncode == 0, run.stdout + run.stderr


@pytest.mark.slow
def test_mypy_finds_nothing():
    run = subprocess.run([_tool("mypy")], cwd=ROOT, capture_output=True, text=True,
                         timeout=1800, env=_env(ROOT))
    assert run.returncode == 0, run.stdout + run.stderr
    assert run.stdout.startswith("Success: no issues found")


def test_the_import_layers_hold():
    run = subprocess.run([_tool("lint-imports")], cwd=ROOT, capture_output=True, text=True,
                         timeout=600, env=_env(ROOT))
    assert run.returncode == 0, run.stdout + run.stderr
    assert "Contracts: 6 kept, 0 broken." in run.stdout


def _copy_of_the_packages(tmp_path: pathlib.Path) -> pathlib.Path:
    """The three packages' Python files and pyproject.toml, in a folder of their own."""
    for package in PACKAGES:
        for src in (ROOT / package).rglob("*.py"):
            dst = tmp_path / src.relative_to(ROOT)
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copyfile(src, dst)
    shutil.copyfile(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    return tmp_path


LAYERS = "layers: each package imports only from the packages below it"


def _lint_imports_in_fork(folder: pathlib.Path, args: list[str],
                          timeout: float = 600.0) -> tuple[int, str, str]:
    """``lint-imports ARGS`` run in ``folder`` as its entry point runs it
    (``importlinter.cli.lint_imports_command``), in a process forked from this one:
    import-linter is imported once in the test process (about 0.3 s of CPU a run in an
    interpreter of its own), the child finds the packages of ``folder`` (those this
    process loaded are dropped from its ``sys.modules``).  Exit code, stdout, stderr;
    a run that does not end within ``timeout`` (a hang) fails the test.
    :func:`test_the_import_layers_hold` runs the tool itself."""
    _tool("lint-imports")
    from importlinter.cli import lint_imports_command

    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        for stream in (sys.stdout, sys.stderr):
            stream.flush()
        pid = os.fork()
        if pid == 0:  # pragma: no cover - the child ends with os._exit
            code = 70
            try:
                os.dup2(out.fileno(), 1)
                os.dup2(err.fileno(), 2)
                sys.stdout = open(1, "w", closefd=False)
                sys.stderr = open(2, "w", closefd=False)
                os.chdir(folder)
                os.environ["PYTHONPATH"] = str(folder)
                sys.path.insert(0, str(folder))
                for name in [m for m in sys.modules if m.split(".")[0] in PACKAGES]:
                    del sys.modules[name]
                importlib.invalidate_caches()
                lint_imports_command.main(args=args, prog_name="lint-imports")
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else 1
            except BaseException:  # noqa: BLE001 - a traceback, as Python prints it
                traceback.print_exc()
                code = 1
            finally:
                for stream in (sys.stdout, sys.stderr):
                    stream.flush()
                os._exit(code)
        ready, status = wait_or_kill(pid, timeout)
        assert ready, f"lint-imports {' '.join(args)} did not end within {timeout} s"
        out.seek(0)
        err.seek(0)
        return (os.waitstatus_to_exitcode(status), out.read().decode("utf-8", "replace"),
                err.read().decode("utf-8", "replace"))


@pytest.mark.parametrize("module, upward, contract", [
    ("cosim/master/plan.py", "import cosim.study.sweep", LAYERS),
    ("cosim/components/component.py", "from cosim.master import Master", LAYERS),
    # the two upward imports the relayout removed: the report asked the scenario for the
    # versions, the supervisor asked the command line for call_command
    ("cosim/results/report.py", "from cosim.scenario import Scenario", LAYERS),
    ("cosim/runtime/supervisor.py", "from cosim.cli import call_command", LAYERS),
    # siblings of one layer import neither other
    ("cosim/fmi/fmu_component.py", "from cosim.results import RunResult", LAYERS),
    ("fmus/spec.py", "from cosim.errors import StepFailed",
     "the FMU toolchain imports neither the master nor the controllers"),
    ("cosim/analysis/loop.py", "import cosim.master",
     "the exact analysis imports nothing of the master, scenarios or sweeps"),
    ("cosim/results/run_result.py", "import controllers.smc",
     "the master does not import the controllers (they build on it)"),
    ("cosim/study/sweep.py", "import cosim.cli.run", "the library does not import the command line"),
])
def test_an_upward_import_breaks_its_contract(tmp_path, module, upward, contract):
    copy = _copy_of_the_packages(tmp_path)
    path = copy / module
    path.write_text(path.read_text() + f"\n\ndef _upward():\n    {upward}\n")
    code, stdout, stderr = _lint_imports_in_fork(copy, ["--no-cache"])
    assert code == 1, stdout + stderr
    out = " ".join(stdout.split())  # (rich wraps long contract names)
    assert f"{contract} BROKEN" in out, out
    assert "0 broken" not in out


def test_the_fmu_toolchain_loads_no_cosim_and_no_controllers():
    code = ("import sys, fmus.build, fmus.cli, fmus.codegen, fmus.errors, fmus.scaffold, "
            "fmus.spec; print(sorted(m for m in sys.modules "
            "if m.split('.')[0] in ('cosim', 'controllers')))")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=600, env=_env(ROOT), check=True)
    assert run.stdout.strip() == "[]"


def test_cosim_controller_api_loads_no_controllers():
    code = ("import sys, cosim; cosim.SampledController; cosim.sampled_controller; "
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'controllers'))")
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         timeout=600, env=_env(ROOT), check=True)
    assert run.stdout.strip() == "[]"


def test_the_toolchain_errors_are_cosim_errors(tmp_path):
    import cosim
    import cosim.errors
    import fmus.errors
    from controllers import base
    from fmus.spec import load_spec

    for name in ("CosimError", "UserError", "ConfigError", "FMULoadError", "BuildError"):
        assert getattr(cosim.errors, name) is getattr(fmus.errors, name)
    (tmp_path / "variables.toml").write_text('[model]\nname = "M"\n[[variable]]\nname = 1\n')
    with pytest.raises(cosim.errors.ConfigError) as caught:  # what `except` code catches
        load_spec(tmp_path)
    assert isinstance(caught.value, cosim.errors.UserError)  # the CLI: one line, exit 2
    assert str(tmp_path / "variables.toml") in str(caught.value)
    assert base.SampledController is cosim.SampledController
    assert base.Parameter is cosim.Parameter
    assert issubclass(cosim.errors.StepFailed, fmus.errors.CosimError)
