"""The object store of ``fmus.build`` (``object_cache_dir``): an object is compiled again
exactly when a file it is compiled from changes (its C file, a header it includes,
directly or through another header, the compiler), and once when concurrent builds
need it."""

import shutil
import threading
import zipfile
from pathlib import Path

import pytest

import fmus.build as build
from fmus.build import build_fmu

MODELS = Path(__file__).parent / "models"
HANG = 120  # s: only a guard against a hang, never reached when the lock works


def _recording(monkeypatch) -> list[str]:
    """Record the C file of every compile (``-c FILE``) that fmus.build runs."""
    compiled: list[str] = []
    real = build._run_compiler

    def run(compiler, args, what, record):
        if "-c" in args:
            compiled.append(Path(args[args.index("-c") + 1]).name)
        real(compiler, args, what, record)

    monkeypatch.setattr(build, "_run_compiler", run)
    return compiled


def _make_model(root: Path) -> Path:
    """A copy of tests/fmus/models/Feedthrough whose model.c includes a header of its
    own, ``gain.h``, which includes ``inner.h``; ``unused.h`` nobody includes."""
    model = root / "Feedthrough"
    shutil.copytree(MODELS / "Feedthrough", model)
    (model / "inner.h").write_text("#define INNER_MARK 1\n")
    (model / "gain.h").write_text('#include "inner.h"  /* nested */\n')
    (model / "unused.h").write_text("#define UNUSED_MARK 1\n")
    source = model / "model.c"
    source.write_text('#include "gain.h"\n' + source.read_text())
    return model


@pytest.fixture(scope="module")
def store(tmp_path_factory) -> tuple[Path, list[str]]:
    """An object store of this module's own, holding the objects of the FMI 2.0 build of
    :func:`_make_model`'s model, and the C files that build compiled."""
    root = tmp_path_factory.mktemp("objects")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("COSIM_FMU_OBJECTS", str(root / "objects"))
        compiled = _recording(mp)
        build_fmu(_make_model(root), root / "out", 2)
    return root / "objects", sorted(compiled)


@pytest.fixture
def feedthrough(tmp_path, monkeypatch, store) -> Path:
    """A fresh copy of :func:`_make_model`'s model, built with :func:`store`."""
    monkeypatch.setenv("COSIM_FMU_OBJECTS", str(store[0]))
    return _make_model(tmp_path)


def _fake_compiler(monkeypatch, store: Path) -> list[str]:
    """Replace the compiler by one writing its command line into each output (``-o``):
    what fmus.build compiles and links, without the cost of a compiler, into a fresh
    object store ``store`` (the fake objects never meet real ones).  Returns the C files
    compiled."""
    monkeypatch.setenv("COSIM_FMU_OBJECTS", str(store))
    compiled: list[str] = []

    def run(compiler, args, what, record):
        out = Path(args[args.index("-o") + 1])
        if "-c" in args:
            compiled.append(Path(args[args.index("-c") + 1]).name)
        out.write_text(" ".join(args))

    monkeypatch.setattr(build, "_run_compiler", run)
    return compiled


def test_headers_an_object_depends_on(feedthrough, tmp_path):
    src = tmp_path / "staged"
    build._stage_sources(feedthrough, build.load_spec(feedthrough), (2, None), src)
    names = {c: [p.name for p in build._local_headers(src, c)]
             for c in ("model.c", "core.c", "solver.c", "model_vars.c")}
    assert names["model.c"] == ["gain.h", "inner.h", "model_api.h", "model_info.h",
                                "model_vars.h"]
    assert names["core.c"] == ["core.h", "model_info.h", "solver.h"]  # not model_vars.h
    assert names["solver.c"] == ["solver.h"]
    assert names["model_vars.c"] == ["model_info.h", "model_vars.h"]


@pytest.mark.parametrize("version, interface, per_model", [
    (2, None, ["model.c", "model_vars.c"]),
    (3, None, ["model.c", "model_vars.c"]),
    # FMI 1.0's exported names carry the model identifier: its glue is the model's
    (1, "co-simulation", ["fmi1_common.c", "fmi1_cs_glue.c", "model.c", "model_vars.c"]),
    (1, "model-exchange", ["fmi1_common.c", "fmi1_me_glue.c", "model.c", "model_vars.c"]),
])
def test_the_shared_core_compiles_once_for_every_model(tmp_path, monkeypatch, version,
                                                       interface, per_model):
    """fmus/README.md: core.c, solver.c, fmi2_glue.c and fmi3_glue.c do not depend on
    the model (its sizes and flags are data of model_vars.c): a build of a second model
    compiles only its own files, and a third with other sizes (states, indicators,
    inputs) too."""
    compiled = _fake_compiler(monkeypatch, tmp_path / "objects")
    build_fmu(MODELS / "Feedthrough", tmp_path / "a", version, interface)
    shared = sorted(set(compiled) - set(per_model))
    assert "core.c" in shared and "solver.c" in shared
    for model in ("LinearODE", "Step"):
        compiled.clear()
        build_fmu(MODELS / model, tmp_path / model, version, interface)
        assert sorted(compiled) == per_model, model


@pytest.mark.parametrize("edited, recompiled", [
    ("inner.h", ["model.c"]),        # included through gain.h
    ("gain.h", ["model.c"]),
    ("unused.h", []),                # included by no C file: nothing to compile
    ("model.c", ["model.c"]),
])
def test_an_edit_recompiles_what_includes_it(feedthrough, tmp_path, monkeypatch, store,
                                             edited, recompiled):
    assert store[1] == ["core.c", "fmi2_glue.c", "model.c", "model_vars.c", "solver.c"]
    compiled = _recording(monkeypatch)
    first = build_fmu(feedthrough, tmp_path / "a", 2)   # the same sources: no compile
    assert compiled == []
    path = feedthrough / edited
    path.write_text(path.read_text() + "\n/* edited */\n")
    again = build_fmu(feedthrough, tmp_path / "c", 2)
    assert compiled == recompiled
    with zipfile.ZipFile(again) as z, zipfile.ZipFile(first) as z0:
        assert z.read(f"sources/{edited}") != z0.read(f"sources/{edited}")
        library = next(n for n in z.namelist() if n.startswith("binaries/"))
        assert z.read(library) == z0.read(library)   # a comment changes no code


def test_include_through_a_macro_depends_on_every_file(feedthrough, tmp_path, monkeypatch):
    """``#include HEADER`` may read any file of the folder: then an edit of any
    (unused.h here) compiles model.c again."""
    source = feedthrough / "model.c"
    source.write_text('#define HEADER "inner.h"\n#include HEADER\n' + source.read_text())
    compiled = _fake_compiler(monkeypatch, tmp_path / "objects")
    build_fmu(feedthrough, tmp_path / "a", 2)
    compiled.clear()
    (feedthrough / "unused.h").write_text("#define UNUSED_MARK 2\n")
    build_fmu(feedthrough, tmp_path / "b", 2)
    assert compiled == ["model.c"]


def test_compiler_identity_renames_every_object(feedthrough, tmp_path, monkeypatch):
    compiled = _fake_compiler(monkeypatch, tmp_path / "objects")
    other = build.Compiler(command=build.find_compiler().command, identity="other cc 1.0")
    monkeypatch.setattr(build, "find_compiler", lambda: other)
    build_fmu(feedthrough, tmp_path / "b", 2)
    assert sorted(compiled) == ["core.c", "fmi2_glue.c", "model.c", "model_vars.c",
                                "solver.c"]


def test_concurrent_builds_compile_a_shared_object_once(feedthrough, tmp_path, monkeypatch):
    """The FMI 2.0 and 3.0 builds of one model share core.c's object (and model.c's,
    solver.c's, model_vars.c's): built at once in two threads (into a fresh store), the
    second waits for the first's compile of core.c (the object's lock) instead of
    compiling it too."""
    compiled = _fake_compiler(monkeypatch, tmp_path / "objects")
    in_compile, waiting, go = threading.Event(), threading.Event(), threading.Event()
    recording_run = build._run_compiler
    real_lock = build._object_lock

    def run(compiler, args, what, record):
        if record[1] == "core.c" and not in_compile.is_set():
            in_compile.set()            # the first build holds core.c's lock ...
            assert go.wait(HANG)        # ... until the second asks for it
        recording_run(compiler, args, what, record)

    def lock(obj):
        if obj.name.startswith("core-") and in_compile.is_set():
            waiting.set()               # the second build found no object: it waits
        return real_lock(obj)

    monkeypatch.setattr(build, "_run_compiler", run)
    monkeypatch.setattr(build, "_object_lock", lock)
    results: dict[int, Path] = {}
    errors: list[BaseException] = []

    def build_version(version):
        try:
            results[version] = build_fmu(feedthrough, tmp_path / f"v{version}", version)
        except BaseException as exc:  # reported below
            errors.append(exc)
            in_compile.set()
            go.set()

    first = threading.Thread(target=build_version, args=(2,))
    first.start()
    assert in_compile.wait(HANG)
    second = threading.Thread(target=build_version, args=(3,))
    second.start()
    assert waiting.wait(HANG)
    go.set()
    first.join(HANG)
    second.join(HANG)
    assert not errors and sorted(results) == [2, 3]
    assert compiled.count("core.c") == 1
    assert sorted(compiled) == ["core.c", "fmi2_glue.c", "fmi3_glue.c", "model.c",
                                "model_vars.c", "solver.c"]


def test_build_log_has_a_line_per_compiler_run(feedthrough, tmp_path, monkeypatch):
    """``$COSIM_BUILD_LOG`` (fmus/README.md): one line per compile and link, with the
    object's name and the CPU of the compiler; an object found in the store, none."""
    log = tmp_path / "builds.tsv"
    monkeypatch.setenv("COSIM_BUILD_LOG", str(log))
    source = feedthrough / "model.c"
    source.write_text(source.read_text() + "\nint cosim_log_marker = 1;\n")
    build_fmu(feedthrough, tmp_path / "a", 2)
    rows = [line.split("\t") for line in log.read_text().splitlines()]
    objects = {p.name for p in build.object_cache_dir().glob("model-*.o")}
    assert [r[:2] for r in rows] == [["compile", "model.c"], ["link", "Feedthrough.so"]]
    assert rows[0][2] in objects and rows[1][2] == ""
    assert all(0.0 <= float(r[3]) < HANG for r in rows)
