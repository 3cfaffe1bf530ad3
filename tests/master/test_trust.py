"""Scenario and sweep files that run Python code from files are refused on the command
line until trusted (``cosim trust``); the listing shows each entry as parsed; an edit of
the file or of the code makes it untrusted again; ``--trust`` runs once; installed
modules and the Python API need no trust (``docs/master.md``, "Trusting scenario files")."""

from __future__ import annotations

import doctest
import json
import pathlib
import pickle
import subprocess
import sys

import numpy as np
import pytest

import cosim
from cosim.cli import main
from cosim.code.entries import scan
from cosim.code.trust import Approval, require_trusted, store_path
from cosim.errors import UntrustedCode

#: A controller whose import leaves a mark: refused means "never imported".
EVIL = '''
import pathlib
import cosim

pathlib.Path(__file__).with_name("imported.txt").write_text("ran")

@cosim.sampled_controller(inputs=["e"], outputs=["u"], parameters={"k": 2.0})
def X(t, y, p):
    return p.k * y.e
'''

#: The class key and the reference written with TOML escapes: neither "class" nor
#: "evil" appears in the file.
ESCAPED = r'''
connections = ["src.y -> ctrl.e"]
[simulation]
stop = 0.05
step = 0.01
[components.src]
source = "ramp"
[components.ctrl]
"\u0063lass" = "\u0065vil:X"
'''

PLAIN = ESCAPED.replace(r'"\u0063lass" = "\u0065vil:X"', 'class = "{cls}"')

SWEEP = '''
base = "s.toml"
{extra}
[[axis]]
key = "components.ctrl.sample_period"
values = [0.01, 0.02]
[[metric]]
name = "last_u"
kind = "final_value"
signal = "ctrl.u"
'''


@pytest.fixture
def store(tmp_path, monkeypatch):
    """An empty trust store of the test's own."""
    monkeypatch.setenv("COSIM_TRUST_DIR", str(tmp_path / "store"))
    return tmp_path / "store" / "trusted.json"


def scenario(folder, text=ESCAPED):
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "evil.py").write_text(EVIL)
    path = folder / "s.toml"
    path.write_text(text)
    return path


def run(path, capsys, *extra):
    """``cosim run PATH`` in this process (the run itself in its supervised child, on the
    interpreted engine: the trust checks come before the engine, and the child loads no
    compiled loop)."""
    code = main(["run", str(path), "--out", str(path.parent / "out"), "--no-report",
                 "--no-plots", "--set", "simulation.compiled=false", *extra])
    return code, capsys.readouterr()


def test_escaped_class_key_is_refused_with_the_parsed_listing(tmp_path, store, capsys):
    path = scenario(tmp_path)
    assert "class" not in path.read_text() and "evil" not in path.read_text()
    code, out = run(path, capsys)
    assert code == 2
    assert not (tmp_path / "imported.txt").exists()  # evil.py never imported
    assert not (tmp_path / "out").exists()
    lines = out.err.splitlines()
    assert lines[0] == (f"cosim: error: {path}: not trusted: it runs Python code from files "
                        f"(a path, or beside it); its code-loading entries, as parsed:")
    assert lines[1] == f"  {path} (never trusted):"
    assert lines[2] == f'    components.ctrl.class = "evil:X"    runs {tmp_path / "evil.py"}'
    assert lines[3] == (f"read these entries and the files they run; to trust them: "
                        f"cosim trust {path} (or add --trust to run once)")
    assert len(lines) == 4 and "Traceback" not in out.err
    assert not store.exists()  # refusing writes nothing


def test_the_refusal_shown_in_docs_master(tmp_path, store, capsys, monkeypatch):
    doc = (pathlib.Path(__file__).resolve().parents[2] / "docs" / "master.md").read_text()
    block = doc.split("    $ cosim run s.toml\n", 1)[1].split("\n\n", 1)[0]
    expected = "".join(line[4:] + "\n" for line in block.splitlines())
    scenario(tmp_path)
    monkeypatch.chdir(tmp_path)
    assert main(["run", "s.toml"]) == 2
    assert capsys.readouterr().err == expected
    assert not (tmp_path / "imported.txt").exists()


def test_refused_from_a_real_process_exit_2_no_traceback(tmp_path, store):
    path = scenario(tmp_path)
    res = subprocess.run([sys.executable, "-m", "cosim.cli", "run", str(path), "--out",
                          str(tmp_path / "out")], capture_output=True, text=True, timeout=300)
    assert res.returncode == 2, res.stderr
    assert 'components.ctrl.class = "evil:X"' in res.stderr
    assert "Traceback" not in res.stderr and res.stdout == ""
    assert not (tmp_path / "imported.txt").exists()


def test_trust_then_run_then_edits_refused_again(tmp_path, store, capsys):
    path = scenario(tmp_path)
    assert main(["trust", str(path)]) == 0
    out = capsys.readouterr().out
    assert out == (f"trusted {path}:\n"
                   f'  components.ctrl.class = "evil:X"    runs {tmp_path / "evil.py"}\n')
    record = json.loads(store.read_text())["files"][str(path)]
    import hashlib

    assert record["sha256"] == hashlib.sha256(path.read_bytes()).hexdigest()
    assert record["code"] == {str(tmp_path / "evil.py"):
                              hashlib.sha256((tmp_path / "evil.py").read_bytes()).hexdigest()}
    assert record["entries"] == ['components.ctrl.class = "evil:X"']

    code, _ = run(path, capsys)
    assert code == 0 and (tmp_path / "imported.txt").read_text() == "ran"
    u = np.genfromtxt(tmp_path / "out" / "result.csv", delimiter=",", names=True)["ctrlu"]
    np.testing.assert_allclose(u, 2.0 * np.arange(6) * 0.01)  # u = k * ramp(t)

    (tmp_path / "evil.py").write_text(EVIL.replace("2.0", "3.0"))  # the code edited
    code, out = run(path, capsys)
    assert code == 2
    assert f"  {path} ({tmp_path / 'evil.py'} edited since it was trusted):\n" in out.err
    assert main(["trust", str(path)]) == 0
    capsys.readouterr()
    assert run(path, capsys)[0] == 0

    path.write_text(path.read_text() + "\n# a comment\n")  # the scenario edited
    code, out = run(path, capsys)
    assert code == 2 and f"  {path} (edited since it was trusted):" in out.err


def test_new_local_file_shadowing_an_installed_module_is_refused(tmp_path, store, capsys):
    path = scenario(tmp_path, PLAIN.format(cls="cosim_trust_shadow:X"))
    (tmp_path / "evil.py").unlink()
    code, out = run(path, capsys)  # no such module anywhere: an import error, not trust
    assert code == 2 and "cannot import module 'cosim_trust_shadow'" in out.err
    (tmp_path / "cosim_trust_shadow.py").write_text(EVIL)
    code, out = run(path, capsys)
    assert code == 2 and "(never trusted)" in out.err
    assert f"runs {tmp_path / 'cosim_trust_shadow.py'}" in out.err


def test_trust_flag_runs_once_and_records_nothing(tmp_path, store, capsys):
    path = scenario(tmp_path)
    code, _ = run(path, capsys, "--trust")
    assert code == 0 and (tmp_path / "imported.txt").exists()
    assert not store.exists()
    assert run(path, capsys)[0] == 2


def test_revoke(tmp_path, store, capsys):
    path = scenario(tmp_path)
    assert main(["trust", str(path)]) == 0
    assert main(["trust", "--revoke", str(path)]) == 0
    assert capsys.readouterr().out.endswith(f"revoked {path}\n")
    assert json.loads(store.read_text())["files"] == {}
    code, out = run(path, capsys)
    assert code == 2 and "(never trusted)" in out.err
    assert main(["trust", "--revoke", str(path)]) == 2
    assert capsys.readouterr().err == (f"cosim: error: {path}: not trusted (not in the trust "
                                       f"store {store})\n")


def test_list_marks_changed_files(tmp_path, store, capsys):
    a, b = scenario(tmp_path / "a"), scenario(tmp_path / "b")
    assert main(["trust", str(a), str(b)]) == 0
    (tmp_path / "b" / "evil.py").write_text(EVIL + "\n")
    capsys.readouterr()
    assert main(["trust", "--list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == f"trust store {store}: 2 file(s)"
    assert lines[1].startswith(f"{a}  trusted ") and lines[1].endswith("(unchanged)")
    assert lines[2] == '  components.ctrl.class = "evil:X"'
    assert lines[3].startswith(f"{b}  trusted ")
    assert lines[3].endswith(f"(not trusted now: {tmp_path / 'b' / 'evil.py'} edited since it "
                             f"was trusted)")


@pytest.mark.parametrize("cls", ["controllers.smc:SlidingModeController",
                                 "cosim.components.mock:MockComponent"])
def test_installed_module_classes_need_no_trust(tmp_path, store, cls):
    path = tmp_path / "s.toml"
    path.write_text(PLAIN.format(cls=cls).replace('connections = ["src.y -> ctrl.e"]', ""))
    assert scan(path)[0].entries == ()
    assert require_trusted(path).code == {}
    # a copy of the bundle beside the scenario is never loaded, so it is not code to trust
    (tmp_path / "controllers").mkdir()
    (tmp_path / "controllers" / "__init__.py").write_text("raise SystemExit('copy')\n")
    assert scan(path)[0].entries == ()
    assert not store.exists()


def test_trust_of_a_file_without_code_or_not_toml(tmp_path, store, capsys):
    path = tmp_path / "s.toml"
    path.write_text(PLAIN.format(cls="cosim.components.mock:MockComponent"))
    assert main(["trust", str(path)]) == 0
    assert capsys.readouterr().out == f"{path} loads no Python code from files: nothing to trust\n"
    path.write_text("[simulation\n")
    assert main(["trust", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"cosim: error: {path}: invalid TOML: ") and err.count("\n") == 1
    assert err.endswith("; nothing trusted\n")
    assert main(["trust", str(tmp_path / "nope.toml")]) == 2
    assert capsys.readouterr().err == \
        f"cosim: error: {tmp_path / 'nope.toml'}: no such file to trust\n"
    assert not store.exists()


def test_fmu_files_are_not_code_entries(tmp_path):
    (tmp_path / "plant.fmu").write_bytes(b"PK")
    path = tmp_path / "s.toml"
    path.write_text('[components.plant]\nfmu = "plant.fmu"\n')
    assert scan(path)[0].entries == ()  # native code, outside the trust check (documented)


def test_installed_module_class_runs_without_trust(tmp_path, store, capsys):
    path = tmp_path / "s.toml"
    path.write_text(PLAIN.format(cls="cosim.components.mock:MockComponent").replace(
        '"src.y -> ctrl.e"', '"src.y -> ctrl.u"'))
    code, out = run(path, capsys)
    assert code == 0, out.err
    assert not store.exists()


def test_python_api_loads_without_trust(tmp_path, store):
    result = cosim.load_scenario(scenario(tmp_path)).run()  # the program's own choice
    np.testing.assert_allclose(result["ctrl.u"], 2.0 * result["time"])
    with pytest.raises(UntrustedCode, match="never trusted"):
        require_trusted(tmp_path / "s.toml")  # what a program that takes files calls


def test_entries_anywhere_are_listed_with_escapes_shown(tmp_path):
    (tmp_path / "evil.py").write_text(EVIL)
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "__init__.py").write_text("")
    (tmp_path / "pkg" / "laws.py").write_text("")
    path = tmp_path / "s.toml"
    path.write_text('title = "./\\u0435vil.py:X"\n'  # a Cyrillic look-alike e
                    '[variants.v]\n"components.ctrl.class" = "./evil.py:X"\n'
                    '[variants.w.components.ctrl]\nclass = "pkg.laws:Y"\n'
                    'x = ["a", "evil:X"]\n'
                    '[components.ctrl]\nclass = "controllers.smc:SlidingModeController"\n')
    (tmp_path / "\u0435vil.py").write_text(EVIL)  # the look-alike file exists too
    [f] = scan(path)
    assert [str(e) for e in f.entries] == [
        'title = "./\\u0435vil.py:X"',
        'variants.v."components.ctrl.class" = "./evil.py:X"',
        'variants.w.components.ctrl.class = "pkg.laws:Y"',
        'variants.w.components.ctrl.x[1] = "evil:X"',
    ]
    assert f.entries[2].sources == (str(tmp_path / "pkg" / "__init__.py"),
                                    str(tmp_path / "pkg" / "laws.py"))
    assert sorted(f.code) == sorted([str(tmp_path / "\u0435vil.py"), str(tmp_path / "evil.py"),
                                     str(tmp_path / "pkg" / "__init__.py"),
                                     str(tmp_path / "pkg" / "laws.py")])


def test_guard_refuses_code_not_checked(tmp_path):
    path = scenario(tmp_path)
    with Approval({}, "cosim trust s.toml").enforced():
        with pytest.raises(UntrustedCode, match=r'components\.ctrl\.class = "evil:X" would '
                                                r'run .*evil\.py, which is not among the '
                                                r'trusted code'):
            cosim.load_scenario(path)
    assert not (tmp_path / "imported.txt").exists()
    cosim.load_scenario(path)  # the guard is gone after the block
    evil = tmp_path / "evil.py"
    approved = Approval(scan(path)[0].code)
    evil.write_text(EVIL + "\n# edited after the check\n")
    with approved.enforced(), pytest.raises(UntrustedCode, match="it changed since"):
        cosim.load_scenario(path)


def test_set_on_the_command_line_is_the_users_own(tmp_path, store, capsys):
    path = tmp_path / "s.toml"
    path.write_text(PLAIN.format(cls="cosim.components.mock:MockComponent").replace(
        '"src.y -> ctrl.e"', '"src.y -> ctrl.u"'))
    (tmp_path / "evil.py").write_text(EVIL)
    code, out = run(path, capsys, "--set", "components.ctrl.class=evil:X",
                    "--set", 'connections=["src.y -> ctrl.e"]')
    assert code == 0, out.err
    assert (tmp_path / "imported.txt").exists()


def test_corrupt_store_is_one_line(tmp_path, store, capsys):
    store.parent.mkdir()
    store.write_text("{not json")
    path = scenario(tmp_path)
    code, out = run(path, capsys)
    assert code == 2 and out.err.count("\n") == 1
    assert out.err.startswith(f"cosim: error: {store}: the trust store is not valid (invalid "
                              f"JSON: ")


def test_store_location(monkeypatch, tmp_path):
    monkeypatch.delenv("COSIM_TRUST_DIR")
    monkeypatch.setenv("XDG_CONFIG_HOME", str(tmp_path / "xdg"))
    assert store_path() == tmp_path / "xdg" / "cosim" / "trusted.json"
    monkeypatch.delenv("XDG_CONFIG_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert store_path() == tmp_path / "home" / ".config" / "cosim" / "trusted.json"


# ---------------------------------------------------------------------- sweeps
def test_sweep_set_naming_code_is_refused(tmp_path, store, capsys):
    scenario(tmp_path, PLAIN.format(cls="cosim.components.mock:MockComponent").replace(
        '"src.y -> ctrl.e"', '"src.y -> ctrl.u"'))
    sweep = tmp_path / "sw.toml"
    sweep.write_text(SWEEP.format(extra='set = { "components.ctrl.class" = "./evil.py:X", '
                                        '"connections" = ["src.y -> ctrl.e"] }'))
    code = main(["sweep", str(sweep), "--out", str(tmp_path / "out"), "--workers", "1",
                 "--no-report", "--no-progress"])
    err = capsys.readouterr().err
    assert code == 2 and not (tmp_path / "imported.txt").exists()
    assert f"  {sweep} (never trusted):\n" in err
    assert f'    set."components.ctrl.class" = "./evil.py:X"    runs {tmp_path / "evil.py"}\n' \
        in err
    assert f"cosim trust {sweep} (or add --trust" in err


def test_sweep_runner_beside_it_is_refused(tmp_path, store, capsys):
    (tmp_path / "points.py").write_text("def f(o):\n    return {}\n")
    sweep = tmp_path / "sw.toml"
    sweep.write_text('runner = "points:f"\n[[axis]]\nkey = "h"\nvalues = [1]\n'
                     '[[metric]]\nname = "m"\nkind = "final_value"\nsignal = "x"\n')
    assert main(["sweep", str(sweep), "--out", str(tmp_path / "out")]) == 2
    assert f'    runner = "points:f"    runs {tmp_path / "points.py"}\n' \
        in capsys.readouterr().err


def _sweep_over_local_class(tmp_path):
    scenario(tmp_path, PLAIN.format(cls="evil:X"))
    sweep = tmp_path / "sw.toml"
    sweep.write_text(SWEEP.format(extra=""))
    return sweep


def test_sweep_needs_its_base_trusted_and_workers_do_not_check(tmp_path, store, capsys):
    sweep = _sweep_over_local_class(tmp_path)
    argv = ["sweep", str(sweep), "--out", str(tmp_path / "out"), "--workers", "2",
            "--no-report", "--no-progress"]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert f"  {tmp_path / 's.toml'} (never trusted):\n" in err  # the base scenario's entry
    assert 'components.ctrl.class = "evil:X"' in err and f"cosim trust {sweep}" in err
    assert main(["trust", str(tmp_path / "s.toml")]) == 0  # the sweep adds no code
    capsys.readouterr()
    assert main(argv) == 0, capsys.readouterr().err  # worker processes check nothing again
    summary = np.genfromtxt(tmp_path / "out" / "summary.csv", delimiter=",", names=True,
                            dtype=None, encoding="utf-8")
    # u = 2 * ramp held from the last sample: 2 * 0.05 (T = 0.01), 2 * 0.04 (T = 0.02)
    np.testing.assert_allclose(sorted(summary["last_u"]), [0.08, 0.1])


def test_trust_of_a_sweep_records_its_base(tmp_path, store, capsys):
    sweep = _sweep_over_local_class(tmp_path)
    assert main(["trust", str(sweep)]) == 0
    assert capsys.readouterr().out.startswith(f"trusted {tmp_path / 's.toml'}:\n")
    assert require_trusted(sweep).code == {
        str(tmp_path / "evil.py"): scan(tmp_path / "s.toml")[0].code[str(tmp_path / "evil.py")]}
    assert main(["trust", "--revoke", str(sweep)]) == 0
    assert capsys.readouterr().out == f"revoked {tmp_path / 's.toml'}\n"


def test_pickled_scenario_runs_in_a_process_with_an_empty_store(tmp_path, store):
    # the interpreted engine: the new interpreter then does not load numba (the trust
    # the pickle carries does not depend on the engine)
    blob = pickle.dumps(cosim.load_scenario(scenario(tmp_path),
                                            overrides={"simulation.compiled": False}))
    code = ("import pickle, sys; r = pickle.loads(sys.stdin.buffer.read()).run(); "
            "print(r.status, float(r['ctrl.u'][-1]))")
    res = subprocess.run([sys.executable, "-c", code], input=blob, capture_output=True,
                         timeout=300)
    assert res.returncode == 0, res.stderr.decode()
    assert res.stdout.decode().split() == ["ok", "0.1"]
    assert not store.exists()


def test_doctests():
    from cosim.code import entries as code_entries
    from cosim.code import references

    for module in (code_entries, references):
        result = doctest.testmod(module)
        assert result.failed == 0 and result.attempted > 0, module.__name__


def test_toml_value_reads_back_exactly():
    """What the SSP import and the scenario skeleton write: every value reads back as
    TOML to itself (floats bit for bit, strings with quotes, escapes and non-ASCII)."""
    import math
    import tomllib

    from cosim.code.entries import toml_value

    value = {"x": [0.1, 1e-300, -0.0, 3, True, float("-inf")], "s": 'é "q" \\ \n\t',
             "a.b": {"inner": (1, 2)}, "big": 2**62}
    back = tomllib.loads(f"v = {toml_value(value)}")["v"]
    assert back == {**value, "a.b": {"inner": [1, 2]}}
    assert math.copysign(1.0, back["x"][2]) == -1.0
    assert math.isnan(tomllib.loads(f"v = {toml_value(float('nan'))}")["v"])
