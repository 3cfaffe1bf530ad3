"""Scenarios and sweeps name classes (and point functions) from Python files beside them:
the scenario's folder first, then the installed packages; without touching sys.path or
leaving the plain module name in sys.modules; re-resolved in worker processes."""

from __future__ import annotations

import concurrent.futures as cf
import multiprocessing
import pickle
import sys
import textwrap

import numpy as np
import pytest

import cosim
from cosim.cli import main
from cosim.errors import ConfigError

GAIN_CLASS = '''
import cosim

@cosim.sampled_controller(inputs=["e"], outputs=["u"], parameters={{"k": {k}}})
def Gain(t, y, p):
    return p.k * y.e

class NotAComponent:
    def __init__(self, *a, **kw):
        open({marker!r}, "w").write("constructed")

def helper():
    return 1
'''

SCENARIO = '''
connections = ["src.y -> ctrl.e"]
[simulation]
stop = 0.05
step = 0.01
[components.src]
source = "ramp"
[components.ctrl]
class = "{cls}"
'''


def make(folder, cls="gains:Gain", k=2.0, marker="never"):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "gains.py").write_text(GAIN_CLASS.format(k=k, marker=str(marker)))
    path = folder / "s.toml"
    path.write_text(SCENARIO.format(cls=cls))
    return path


@pytest.mark.parametrize("ref", ["gains:Gain", "./gains.py:Gain", "gains.py:Gain"])
def test_class_beside_the_scenario(tmp_path, ref):
    path_before, mods_before = list(sys.path), set(sys.modules)
    result = cosim.load_scenario(make(tmp_path, ref)).run()
    t = result["time"]
    np.testing.assert_array_equal(result["ctrl.u"], 2.0 * t)  # u = k * ramp(t)
    assert sys.path == path_before
    assert "gains" not in sys.modules
    assert all(m.startswith("_cosim_local_") for m in set(sys.modules) - mods_before
               if "gains" in m)


def test_two_folders_two_modules_of_one_name(tmp_path):
    a = cosim.load_scenario(make(tmp_path / "a", k=2.0)).run()
    b = cosim.load_scenario(make(tmp_path / "b", k=5.0)).run()
    np.testing.assert_array_equal(a["ctrl.u"] * 2.5, b["ctrl.u"])


def test_package_beside_with_relative_import(tmp_path):
    pkg = tmp_path / "mylib"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "laws.py").write_text("GAIN = 3.0\n")
    (pkg / "ctrl.py").write_text(textwrap.dedent('''
        import cosim
        from .laws import GAIN

        @cosim.sampled_controller(inputs=["e"], outputs=["u"])
        def G(t, y, p):
            return GAIN * y.e
    '''))
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.format(cls="mylib.ctrl:G"))
    r = cosim.load_scenario(path).run()
    np.testing.assert_array_equal(r["ctrl.u"], 3.0 * r["time"])


def test_installed_module_when_nothing_beside(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.format(cls="cosim.components.mock:MockComponent").replace(
        "src.y -> ctrl.e", "src.y -> ctrl.u"))
    assert cosim.load_scenario(path).spec.components[1].base_dir == ""


def test_editing_the_file_changes_key_and_result(tmp_path):
    path = make(tmp_path, k=2.0)
    s1 = cosim.load_scenario(path)
    r1 = s1.run()
    import os
    import time

    make(tmp_path, k=4.0)
    st = (tmp_path / "gains.py").stat()
    os.utime(tmp_path / "gains.py", ns=(st.st_atime_ns, st.st_mtime_ns + 10**9))
    time.sleep(0.01)
    s2 = cosim.load_scenario(path)
    assert s2.key() != s1.key()
    np.testing.assert_array_equal(s2.run()["ctrl.u"], 2.0 * r1["ctrl.u"])


MISTAKES = [
    ("gains:Nope", "module 'gains' has no class 'Nope' (classes there: Gain)"),
    ("gains:helper", "gains:helper is a function, not a cosim Component class "
                     "(classes there: Gain)"),
    ("gains:NotAComponent", "gains:NotAComponent is a class, not a cosim Component class"),
    ("controllers.smc:Nope", "module 'controllers.smc' has no class 'Nope' (classes there: "
                             "SlidingModeController)"),
    ("nowhere_xyz:Thing", "cannot import module 'nowhere_xyz'"),
    ("./missing.py:X", "no such Python file"),
    ("bad syntax", "expected 'package.module:ClassName' or 'file.py:ClassName'"),
]


@pytest.mark.parametrize("ref,words", MISTAKES, ids=[m[0] for m in MISTAKES])
def test_class_mistakes_are_one_line(tmp_path, capsys, ref, words):
    marker = tmp_path / "constructed.txt"
    path = make(tmp_path, ref, marker=marker)
    with pytest.raises(ConfigError) as exc:
        cosim.load_scenario(path)
    msg = str(exc.value)
    assert msg.startswith(f"{path}: components.ctrl.class: ") and words in msg, msg
    assert not marker.exists()  # checked to be a Component class before construction
    assert main(["run", str(path), "--out", str(tmp_path / "out"), "--trust"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("cosim: error: ") and err.count("\n") == 1


def test_error_in_the_users_file_names_file_and_line(tmp_path):
    (tmp_path / "broken.py").write_text("x = 1\ndef f(:\n")
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.format(cls="broken:X"))
    with pytest.raises(ConfigError, match=r"broken.py line 2 failed: SyntaxError"):
        cosim.load_scenario(path)
    (tmp_path / "raises.py").write_text("raise RuntimeError('no licence')\n")
    path.write_text(SCENARIO.format(cls="raises:X"))
    with pytest.raises(ConfigError, match="RuntimeError: no licence"):
        cosim.load_scenario(path)
    assert "broken" not in str(list(sys.modules)) and "raises" not in sys.modules


def _run_pickled(blob: bytes) -> np.ndarray:
    return pickle.loads(blob).run()["ctrl.u"]


def test_pickled_scenario_runs_in_a_fresh_process(tmp_path):
    """A spawned process (as a sweep or Dask worker) re-resolves the class from its path
    (the interpreted engine, here and there: the spawned process then loads no numba)."""
    scenario = cosim.load_scenario(make(tmp_path, k=7.0),
                                   overrides={"simulation.compiled": False})
    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(1, mp_context=ctx) as pool:
        remote = pool.submit(_run_pickled, pickle.dumps(scenario)).result(timeout=120)
    np.testing.assert_array_equal(remote, scenario.run()["ctrl.u"])


POINT_FN = '''
import numpy as np
from cosim.study import point_runner


@point_runner
def point(overrides):
    t = np.linspace(0.0, 1.0, 11)
    return np.array(list(zip(t, overrides["a"] * t)), dtype=[("time", float), ("y", float)])
'''


def test_sweep_runner_and_class_beside_in_worker_processes(tmp_path):
    from cosim.study import load_sweep

    (tmp_path / "points.py").write_text(POINT_FN)
    (tmp_path / "fn.toml").write_text(
        'runner = "points:point"\n[[axis]]\nkey = "a"\nvalues = [1.0, 2.0, 3.0]\n'
        '[[metric]]\nname = "yend"\nkind = "final_value"\nsignal = "y"\n')
    rows = load_sweep(tmp_path / "fn.toml").run(tmp_path / "out_fn", workers=2,
                                                 progress=False).rows
    assert [r["yend"] for r in rows] == [1.0, 2.0, 3.0]
    make(tmp_path / "cls", k=2.0)
    (tmp_path / "cls" / "sw.toml").write_text(
        'base = "s.toml"\n[[axis]]\nkey = "components.ctrl.parameters.k"\n'
        'values = [1.0, 3.0]\n[[metric]]\nname = "uend"\nkind = "final_value"\n'
        'signal = "ctrl.u"\n')
    rows = load_sweep(tmp_path / "cls" / "sw.toml").run(tmp_path / "out_cls", workers=2,
                                                        progress=False).rows
    assert [r["status"] for r in rows] == ["ok", "ok"]
    np.testing.assert_allclose([r["uend"] for r in rows], [0.05, 0.15], rtol=1e-12)


def test_the_bundles_own_packages_are_never_shadowed(tmp_path):
    """A folder `controllers/` (or `cosim/`) beside a scenario does not replace the
    installed package: a second copy of cosim would not share its Component class."""
    (tmp_path / "controllers").mkdir()
    (tmp_path / "controllers" / "__init__.py").write_text("raise RuntimeError('shadow')\n")
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.format(cls="cosim.components.mock:MockComponent").replace(
        "src.y -> ctrl.e", "src.y -> ctrl.u"))
    assert cosim.load_scenario(path).run().ok
    path.write_text(SCENARIO.format(cls="controllers.smc:SlidingModeController").replace(
        'connections = ["src.y -> ctrl.e"]', "connections = []"))
    assert cosim.load_scenario(path).spec.components[1].base_dir == ""  # the installed one


def test_a_file_beside_comes_before_an_installed_module(tmp_path):
    (tmp_path / "fractions.py").write_text(GAIN_CLASS.format(k=6.0, marker="never"))
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.format(cls="fractions:Gain"))
    r = cosim.load_scenario(path).run()
    np.testing.assert_array_equal(r["ctrl.u"], 6.0 * r["time"])
    import fractions

    assert not hasattr(fractions, "Gain")  # the standard module is untouched


def test_the_folder_on_sys_path_changes_nothing(tmp_path, monkeypatch):
    """In a notebook or `python -c` the scenario's folder is often on sys.path: the file
    is still loaded by path (same key as from elsewhere, reloaded after an edit)."""
    path = make(tmp_path, k=2.0)
    key = cosim.load_scenario(path).key()
    monkeypatch.syspath_prepend(str(tmp_path))
    s = cosim.load_scenario(path)
    assert s.key() == key and s.spec.components[1].base_dir == str(tmp_path)
    assert "gains" not in sys.modules


def _call(blob: bytes, arg):
    return pickle.loads(blob)(arg)


def test_local_runner_function_is_re_resolved_in_a_spawned_worker(tmp_path):
    from cosim.code.references import LocalFunction

    (tmp_path / "points.py").write_text(POINT_FN)
    fn = LocalFunction("points:point", str(tmp_path))
    assert (fn.__module__, fn.__qualname__) == ("points", "point")  # the sweep's key name
    ctx = multiprocessing.get_context("spawn")
    with cf.ProcessPoolExecutor(1, mp_context=ctx) as pool:
        remote = pool.submit(_call, pickle.dumps(fn), {"a": 2.0}).result(timeout=120)
    np.testing.assert_array_equal(remote["y"], fn({"a": 2.0})["y"])


def test_imported_base_classes_are_not_listed_as_candidates(tmp_path):
    (tmp_path / "ctl.py").write_text(
        "from cosim import Controller, SampledController\n\n"
        "class P(Controller):\n    inputs = ['e']\n    outputs = ['u']\n\n"
        "    def law(self, t, y, p):\n        return y.e\n")
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.format(cls="ctl:Nope"))
    with pytest.raises(ConfigError, match=r"has no class 'Nope' \(classes there: P\)"):
        cosim.load_scenario(path)


def test_sibling_import_gets_a_hint(tmp_path):
    (tmp_path / "helpers.py").write_text("K = 2.0\n")
    (tmp_path / "ctl.py").write_text("import helpers\n")
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.format(cls="ctl:P"))
    with pytest.raises(ConfigError, match="No module named 'helpers'; a file beside a "
                                          "scenario is loaded alone: make the files a package"):
        cosim.load_scenario(path)


@pytest.mark.parametrize("ref", ["gains:Gain", "./gains.py:Gain", "gains.py:Gain"])
def test_result_json_names_a_class_beside_the_scenario_as_written(tmp_path, ref, capsys):
    import json

    path = make(tmp_path, ref)
    assert main(["trust", str(path)]) == 0  # the scenario runs code beside it
    assert main(["run", str(path), "--out", str(tmp_path / "out")]) == 0
    meta = json.loads((tmp_path / "out" / "result.json").read_text())
    assert meta["components"]["ctrl"]["type"] == ref
    assert meta["components"]["ctrl"]["source"] == str(tmp_path / "gains.py")
    assert meta["components"]["src"]["type"] == "cosim.components.sources.Ramp"
    for name in ("result.json", "report.html"):   # the private module name nowhere
        assert "_cosim_local_" not in (tmp_path / "out" / name).read_text()


def test_an_installed_class_is_named_as_written_too():
    import pathlib
    import tomllib

    path = pathlib.Path(__file__).parents[2] / "scenarios" / "rascon2012_fig4.toml"
    written = tomllib.loads(path.read_text())["components"]["ctrl"]["class"]
    result = cosim.load_scenario(path, {"simulation.stop": 0.01}).run()
    assert result.metadata["components"]["ctrl"]["type"] == written
    assert written.startswith("controllers.")


def test_a_master_built_in_python_names_a_local_class_by_its_file(tmp_path):
    from cosim.code.references import resolve
    from cosim.components.sources import Ramp
    from cosim.master import Connection, Master, MasterOptions

    make(tmp_path)
    cls = resolve("gains:Gain", tmp_path, "components.ctrl.class").obj
    assert cls.__module__.startswith("_cosim_local_")
    r = Master([Ramp("src"), cls("ctrl")], [Connection("src", "y", "ctrl", "e")],
               MasterOptions(stop=0.02, step=0.01)).run()
    assert r.metadata["components"]["ctrl"]["type"] == f"{(tmp_path / 'gains.py').as_posix()}:Gain"
