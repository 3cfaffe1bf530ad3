"""The build toolchain: compiler discovery, build errors, strict flags, the cache of
``locate``, concurrency, ``variables.toml`` checks and the command line."""

import argparse
import multiprocessing
import os
import shutil
import zipfile
from pathlib import Path

import pytest

import fmus.build as build
from cosim.errors import BuildError, ConfigError, FMULoadError, UserError
from fmus.build import FMUS_DIR, build_fmu, find_compiler, locate
from fmus.spec import load_spec

MODELS = Path(__file__).parent / "models"


def test_missing_compiler_message(monkeypatch, tmp_path):
    monkeypatch.setenv("CC", "/nonexistent/bin/cc")
    monkeypatch.setenv("PATH", "")
    expected = ("no C compiler found (looked for $CC='/nonexistent/bin/cc', cc, gcc, clang): "
                "install gcc, e.g. apt-get install gcc")
    with pytest.raises(BuildError) as info:
        find_compiler()
    assert expected in str(info.value)
    with pytest.raises(BuildError, match="no C compiler found"):
        build_fmu(MODELS / "Feedthrough", tmp_path, 2)
    assert not list(tmp_path.glob("*.fmu"))


def test_compiler_from_cc(monkeypatch):
    gcc = shutil.which("gcc") or shutil.which("cc")
    monkeypatch.setenv("CC", gcc)
    assert find_compiler().command[0] == gcc


@pytest.fixture
def fresh_compiler_cache():
    """The per-process compiler identification cache, empty before and after the test."""
    find_compiler.cache_clear()
    yield
    find_compiler.cache_clear()


def _count_version_calls(monkeypatch):
    calls = []
    real = build.subprocess.run

    def run(cmd, *args, **kwargs):
        if cmd[1:] == ["--version"]:
            calls.append(cmd[0])
        return real(cmd, *args, **kwargs)

    monkeypatch.setattr(build.subprocess, "run", run)
    return calls


def test_compiler_identified_once_per_cc_and_path(plant_tree, monkeypatch, tmp_path,
                                                  fresh_compiler_cache):
    calls = _count_version_calls(monkeypatch)
    first = locate("TwoMassContact", 2)           # builds: identification + compilation
    assert locate("TwoMassContact", 2) == first and locate("TwoMassContact", 3).is_file()
    assert len(calls) == 1, calls
    (tmp_path / "empty").mkdir()
    monkeypatch.setenv("PATH", f"{tmp_path / 'empty'}{os.pathsep}{os.environ['PATH']}")
    assert locate("TwoMassContact", 2) == first    # new PATH: identified again, same key
    assert len(calls) == 2
    monkeypatch.setenv("CC", "/nonexistent/bin/cc")   # not found: falls back to the same cc
    assert locate("TwoMassContact", 2) == first and locate("TwoMassContact", 2) == first
    assert len(calls) == 3


def test_compiler_identity_cached_until_cleared(monkeypatch, tmp_path, fresh_compiler_cache):
    """A compiler replaced in place keeps its identity until cache_clear (documented)."""
    fake = tmp_path / "bin" / "cc"
    fake.parent.mkdir()
    fake.write_text("#!/bin/sh\necho fakecc 1.0\n")
    fake.chmod(0o755)
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(fake.parent))
    assert find_compiler().identity == f"{fake} fakecc 1.0"
    fake.write_text("#!/bin/sh\necho fakecc 2.0\n")
    assert find_compiler().identity == f"{fake} fakecc 1.0"
    find_compiler.cache_clear()
    assert find_compiler().identity == f"{fake} fakecc 2.0"


def _library(fmu: Path) -> bytes:
    with zipfile.ZipFile(fmu) as z:
        return next(z.read(n) for n in z.namelist() if n.startswith("binaries/"))


def test_a_rebuild_compiles_only_the_changed_sources(tmp_path, monkeypatch):
    """fmus.build.object_cache_dir: one object per C file, named by its sources; the same
    model built into another folder links the same objects (the same library, byte for
    byte); after an edit of model.c only model.c is compiled again, and the FMU has it."""
    from fmpy.validation import validate_fmu

    objects = tmp_path / "objects"
    monkeypatch.setenv("COSIM_FMU_OBJECTS", str(objects))
    model = tmp_path / "Feedthrough"
    shutil.copytree(MODELS / "Feedthrough", model)
    first = build_fmu(model, tmp_path / "a", 2)
    with zipfile.ZipFile(first) as z:
        c_files = sorted(Path(n).name for n in z.namelist()
                         if n.startswith("sources/") and n.endswith(".c"))
    compiled = {p.name for p in objects.glob("*.o")}
    assert sorted(n.rsplit("-", 1)[0] + ".c" for n in compiled) == c_files
    again = build_fmu(model, tmp_path / "b", 2)
    assert {p.name for p in objects.glob("*.o")} == compiled
    assert _library(again) == _library(first)
    source = model / "model.c"
    source.write_text(source.read_text() + "\nint cosim_test_marker_symbol = 1;\n")
    edited = build_fmu(model, tmp_path / "c", 2)
    new = {p.name for p in objects.glob("*.o")} - compiled
    assert len(new) == 1 and new.pop().startswith("model-")
    assert b"cosim_test_marker_symbol" not in _library(first)
    assert _library(edited) != _library(first) and validate_fmu(str(edited)) == []


def test_compile_error_is_reported(tmp_path):
    with pytest.raises(BuildError) as info:
        build_fmu(MODELS / "Broken", tmp_path, 2)
    text = str(info.value)
    assert "compiling Broken.so failed" in text
    assert "-Werror" in text and "unused variable" in text and "-fvisibility=hidden" in text
    assert not list(tmp_path.glob("*.fmu"))


def test_only_fmi_symbols_exported(two_mass_fmu, tmp_path):
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("nm not installed")
    import subprocess
    for version, folder in ((2, "linux64"), (3, "x86_64-linux")):
        with zipfile.ZipFile(two_mass_fmu[version]) as z:
            lib = z.extract(f"binaries/{folder}/TwoMassContact.so", tmp_path / str(version))
        out = subprocess.run([nm, "-D", "--defined-only", lib], capture_output=True, text=True,
                             check=True).stdout
        names = [line.split()[-1] for line in out.splitlines() if " T " in line]
        assert names and all(n.startswith(f"fmi{version}") for n in names), names
        assert f"fmi{version}DoStep" in names and "core_do_step" not in names


def test_fmi_version_checked(tmp_path):
    with pytest.raises(ConfigError, match="expected FMI version 1, 2 or 3"):
        build_fmu(MODELS / "Feedthrough", tmp_path, 4)
    with pytest.raises(FMULoadError, match="unknown plant model 'Nope'.*TwoMassContact"):
        locate("Nope")
    assert issubclass(FMULoadError, UserError)


# ---- locate: cache keyed by sources and compiler, rebuilt on change

@pytest.fixture
def plant_tree(tmp_path, monkeypatch):
    """A private copy of fmus/TwoMassContact and an empty cache."""
    tree = tmp_path / "fmus"
    shutil.copytree(FMUS_DIR / "TwoMassContact", tree / "TwoMassContact")
    monkeypatch.setattr(build, "FMUS_DIR", tree)
    monkeypatch.setenv("COSIM_FMU_CACHE", str(tmp_path / "cache"))
    return tree


def test_locate_caches_and_rebuilds_on_change(plant_tree, tmp_path):
    first = locate("TwoMassContact", 2)
    assert first.is_file() and str(first).startswith(str(tmp_path / "cache"))
    mtime = first.stat().st_mtime_ns
    assert locate("TwoMassContact", 2) == first and first.stat().st_mtime_ns == mtime
    third = locate("TwoMassContact", 3)
    assert third != first and "fmi3" in third.parent.name
    with open(plant_tree / "TwoMassContact" / "model.c", "a") as f:
        f.write("\n/* changed */\n")
    changed = locate("TwoMassContact", 2)
    assert changed != first and changed.is_file()
    with zipfile.ZipFile(changed) as z:
        assert b"/* changed */" in z.read("sources/model.c")
    with open(plant_tree / "TwoMassContact" / "readme.md", "a") as f:
        f.write("\nA changed line.\n")
    documented = locate("TwoMassContact", 2)         # the readme is packaged: rebuilt
    assert documented != changed
    with zipfile.ZipFile(documented) as z:
        assert b"A changed line." in z.read("documentation/readme.md")


def test_locate_key_includes_compiler(plant_tree, monkeypatch):
    first = locate("TwoMassContact", 2)
    other = build.Compiler(command=find_compiler().command, identity="another compiler 1.0")
    monkeypatch.setattr(build, "find_compiler", lambda: other)
    assert locate("TwoMassContact", 2) != first


def _locate_in_child(tree, cache, queue):
    os.environ["COSIM_FMU_CACHE"] = cache
    build.FMUS_DIR = Path(tree)
    queue.put(str(locate("TwoMassContact", 2)))


@pytest.mark.slow  # heavy end-to-end (seconds of CPU): python -m pytest -m slow
def test_locate_concurrently(plant_tree, tmp_path):
    ctx = multiprocessing.get_context("fork")
    queue = ctx.Queue()
    procs = [ctx.Process(target=_locate_in_child,
                         args=(str(plant_tree), str(tmp_path / "cache"), queue))
             for _ in range(3)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(120)
    assert [p.exitcode for p in procs] == [0, 0, 0]
    paths = {queue.get(timeout=5) for _ in procs}
    assert len(paths) == 1
    path = Path(paths.pop())
    with zipfile.ZipFile(path) as z:
        assert z.testzip() is None
    leftovers = [p for p in path.parent.iterdir() if p.name != path.name]
    assert leftovers == []


# ---- variables.toml checks

_BASE = """
[model]
name = "M"
[units]
[[variable]]
name = "u"
vr = 1
causality = "input"
start = 0.0
description = "in"
"""


@pytest.mark.parametrize("extra,key,fragment", [
    ('[[variable]]\nname = "y"\nvr = 1\ncausality = "output"\ndescription = "d"\n',
     "variable y.vr", "value reference already used by u"),
    ('[[variable]]\nname = "y"\nvr = 2\ncausality = "output"\nstart = 1.0\ndescription = "d"\n',
     "variable[1] (y).start", "a calculated output has no start value"),
    ('[[variable]]\nname = "p"\nvr = 2\ncausality = "parameter"\ndescription = "d"\n',
     "variable[1] (p).start", "a parameter needs a start value"),
    ('[[variable]]\nname = "y"\nvr = 2\ncausality = "output"\n',
     "variable[1] (y).description", "every variable needs a description"),
    ('[[variable]]\nname = "y"\nvr = 2\ncausality = "output"\nunit = "N"\ndescription = "d"\n',
     "variable y.unit", "unit not declared in [units]"),
    ('[[variable]]\nname = "y"\nvr = 2\ncausality = "sideways"\ndescription = "d"\n',
     "variable[1] (y).causality", "expected parameter, input, output or local"),
    ('[[variable]]\nname = "y"\nvr = 2\ncolour = "red"\ndescription = "d"\n',
     "variable[1].colour", "unknown key"),
    ('[[variable]]\nname = "x"\nvr = 2\ncausality = "output"\nstate = true\ndescription = "d"\n',
     "variable x.state", "a state needs a variable with derivative_of naming it"),
    ('[[variable]]\nname = "p"\nvr = 2\ncausality = "parameter"\nstart = -1.0\nmin = 0.0\n'
     'description = "d"\n', "variable[1] (p).start", "start value outside"),
    ('[[variable]]\nname = "n"\nvr = 2\ncausality = "structuralParameter"\nstart = 3\n'
     'description = "d"\n', "variable[1] (n).type", "a structuralParameter (an array size) is "
     "a UInt64"),
    ('[[variable]]\nname = "n"\nvr = 2\ncausality = "structuralParameter"\ntype = "UInt64"\n'
     'start = 0\ndescription = "d"\n', "variable n.start", "a structuralParameter needs a "
     "start value in 1..10000"),
    ('[[variable]]\nname = "y"\nvr = 2\ncausality = "output"\ndimensions = ["m"]\n'
     'description = "d"\n', "variable[1] (y).dimensions", "names of structural parameters "
     "(none)"),
    ('[[variable]]\nname = "x"\nvr = 2\ncausality = "output"\nstate = true\ndimensions = [3]\n'
     'description = "d"\n[[variable]]\nname = "der(x)"\nvr = 3\nderivative_of = "x"\n'
     'description = "d"\n', "variable der(x).dimensions",
     "a derivative has the dimensions of its state [3]"),
])
def test_spec_errors_name_file_key_value(tmp_path, extra, key, fragment):
    (tmp_path / "variables.toml").write_text(_BASE + extra)
    with pytest.raises(ConfigError) as info:
        load_spec(tmp_path)
    text = str(info.value)
    assert str(tmp_path / "variables.toml") in text and key in text and fragment in text


def test_refuse_event_mode_needs_has_event_mode(tmp_path):
    (tmp_path / "variables.toml").write_text(_BASE.replace("[model]",
                                                           "[model]\nrefuse_event_mode = true"))
    with pytest.raises(ConfigError, match="model.refuse_event_mode: refusing an Event Mode it "
                                          "declares needs has_event_mode = true"):
        load_spec(tmp_path)


def test_array_states_are_counted_by_element_in_the_c_tables(tmp_path):
    """A state of dimensions [3]: NX 3, one offset per element (the glue's
    GetContinuousStates then takes nx = 3)."""
    from fmus.codegen import c_header, c_source

    spec = load_spec(Path(__file__).parents[1] / "conformance" / "models" / "ArrayState")
    assert "#define NX 3" in c_header(spec, 3)
    assert ("const size_t MODEL_X_OFFSET[NX > 0 ? NX : 1] = {offsetof(Variables, x) + 0 * "
            "sizeof(double), offsetof(Variables, x) + 1 * sizeof(double), offsetof(Variables, "
            "x) + 2 * sizeof(double)};") in c_source(spec, 3)


def test_model_info_h_agrees_with_the_generator():
    """fmus/common/model_info.h is written by hand for every model: its type enum is the
    order of codegen's table rows (VT_*), its TEXT_CAPACITY spec.py's, and MODEL_INFO of
    the generated model_vars.c sets every field of its ModelInfo."""
    import re

    from fmus import codegen
    from fmus.spec import TEXT_CAPACITY

    header = (build.COMMON_DIR / "model_info.h").read_text()
    enum = re.search(r"typedef enum \{([^}]*)\} VarType;", header)
    assert enum is not None
    assert [e.strip() for e in enum.group(1).split(",")] == [
        codegen._VT[t] for t in codegen._VT_ORDER]
    assert f"#define TEXT_CAPACITY {TEXT_CAPACITY}\n" in header
    body = re.search(r"typedef struct \{([^}]*)\} ModelInfo;", header)
    assert body is not None
    fields = re.sub(r"/\*.*?\*/", "", body.group(1), flags=re.S)
    declared = re.findall(r"(\w+)\s*[,;]", fields)
    source = codegen.c_source(load_spec(MODELS / "Feedthrough"), 2)
    assert re.findall(r"^    \.(\w+) = ", source, re.M) == declared


def test_spec_missing_file(tmp_path):
    with pytest.raises(ConfigError, match="no variables.toml in the model folder"):
        load_spec(tmp_path)


def test_spec_adds_time_and_solver_settings():
    spec = load_spec(FMUS_DIR / "TwoMassContact")
    assert spec.by_name("time").vr == 0 and spec.by_name("time").causality == "independent"
    assert [spec.by_name(n).vr for n in ("rel_tol", "abs_tol", "max_step")] == [40, 41, 42]
    assert spec.by_name("max_step").unit == "s"
    assert len({v.vr for v in spec.variables}) == len(spec.variables)


# ---- command line

def _cli(argv):
    from fmus.cli import register
    parser = argparse.ArgumentParser(prog="cosim")
    register(parser.add_subparsers())
    args = parser.parse_args(argv)
    return args.func(args)


@pytest.mark.slow  # heavy end-to-end (seconds of CPU): python -m pytest -m slow
def test_cli_build_writes_both_versions(tmp_path, capsys):
    assert _cli(["fmus", "build", "--out", str(tmp_path / "out")]) == 0
    printed = capsys.readouterr().out.split()
    expected = [str(tmp_path / "out" / f"fmi{v}" / f"{model}.fmu")
                for v in (2, 3) for model in ("ConstrainedArm", "TwoMassContact")]
    assert printed == expected
    assert all(Path(p).is_file() for p in expected)


def test_cli_build_one_version_and_list(tmp_path, capsys):
    assert _cli(["fmus", "build", "--out", str(tmp_path), "--fmi-version", "3"]) == 0
    assert capsys.readouterr().out.split() == [str(tmp_path / "fmi3" / f"{model}.fmu")
                                               for model in ("ConstrainedArm", "TwoMassContact")]
    assert _cli(["fmus", "list"]) == 0
    assert {"ConstrainedArm", "TwoMassContact"} <= set(capsys.readouterr().out.split())


def test_cli_missing_compiler_is_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv("CC", "/nonexistent/bin/cc")
    monkeypatch.setenv("PATH", "")
    assert _cli(["fmus", "build", "--out", str(tmp_path)]) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("cosim: error: no C compiler found") and "\n" not in err


def test_cli_unknown_model(tmp_path):
    with pytest.raises(ConfigError, match="--model: unknown model"):
        _cli(["fmus", "build", "--out", str(tmp_path), "--model", "Nope"])


@pytest.mark.slow  # heavy end-to-end (seconds of CPU): python -m pytest -m slow
def test_readme_python_blocks_run(tmp_path, monkeypatch):
    """The Python examples of fmus/README.md run as written."""
    import re
    text = (FMUS_DIR / "README.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert blocks
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("COSIM_FMU_CACHE", str(tmp_path / "cache"))
    for block in blocks:
        exec(compile(block, "fmus/README.md", "exec"), {})
    assert (tmp_path / "fmus-build" / "fmi3" / "TwoMassContact.fmu").is_file()


def test_public_api_has_numpydoc_docstrings():
    import inspect

    import fmus.build
    import fmus.cli
    import fmus.codegen
    import fmus.errors
    import fmus.spec
    for module in (fmus.build, fmus.cli, fmus.codegen, fmus.errors, fmus.spec):
        assert module.__doc__, module.__name__
        for name in module.__all__:
            obj = getattr(module, name)
            if not (inspect.isfunction(obj) or inspect.isclass(obj)):
                continue
            doc = inspect.getdoc(obj) or ""
            assert doc, f"{module.__name__}.{name} has no docstring"
            if inspect.isfunction(obj) and [p for p in inspect.signature(obj).parameters
                                            if p != "self"]:
                assert "Parameters\n----------" in doc, f"{module.__name__}.{name}"
