"""The toolchain's FMI 1.0 builds (``fmi_version=1``): one FMU per interface, the
exported functions prefixed by the model identifier, what FMI 1.0 cannot describe
refused before compiling, ``cosim fmus build --fmi-version 1``, and the built FMUs
against the analytic solution of the model in fmpy."""

import argparse
import shutil
import subprocess
import zipfile
from pathlib import Path

import fmpy
import numpy as np
import pytest

from cosim.errors import ConfigError
from fmus.build import build_cached, build_fmu, locate
from fmus.cli import register

MODELS = Path(__file__).parent / "models"
CONFORMANCE = Path(__file__).parents[1] / "conformance" / "models"


def _cli(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(prog="cosim")
    register(parser.add_subparsers())
    args = parser.parse_args(argv)
    return args.func(args)


@pytest.mark.slow  # two compiles (about 3 s of CPU): python -m pytest -m slow
def test_cli_builds_both_fmi1_interfaces_and_fmpy_runs_them(tmp_path, capsys):
    """``cosim fmus build DIR --fmi-version 1`` writes OUT/fmi1-cs and OUT/fmi1-me; in
    ``fmpy.simulate_fmu`` both give LinearODE's x(t) = x0 exp(-a t) (u = 0, a = 2,
    x0 = 1) to 1e-7 (the embedded solver's and CVode's tolerances)."""
    out = tmp_path / "out"
    assert _cli(["fmus", "build", str(MODELS / "LinearODE"), "--out", str(out),
                 "--fmi-version", "1"]) == 0
    written = capsys.readouterr().out.split()
    assert written == [str(out / "fmi1-cs" / "LinearODE.fmu"),
                       str(out / "fmi1-me" / "LinearODE.fmu")]
    for path, kind in zip(written, ("CoSimulation", "ModelExchange"), strict=True):
        md = fmpy.read_model_description(path, validate=True)
        assert md.fmiVersion == "1.0" and (md.coSimulation is not None) == (kind == "CoSimulation")
        r = fmpy.simulate_fmu(path, stop_time=1.0, output_interval=0.1,
                              relative_tolerance=1e-10)
        np.testing.assert_allclose(r["x"], np.exp(-2.0 * r["time"]), rtol=0, atol=1e-7)
        assert r["time"][-1] == 1.0


def test_readme_fmi1_block_prints_both_builds(tmp_path, monkeypatch, capsys):
    """The command of fmus/README.md "FMI 1.0" prints the two paths it names, the FMUs
    being the cached builds of ``locate(name, 1, interface)`` (the compile itself:
    the slow test above)."""
    import re

    import fmus.cli
    from cosim.cli import main
    from fmus.build import FMUS_DIR

    section = (FMUS_DIR / "README.md").read_text().split("### FMI 1.0", 1)[1]
    block = re.search(r"```sh\n(.*?)```", section, re.S).group(1)
    command, *comments = block.strip().splitlines()
    calls = []

    def build(model_dir, out_dir, version, interface=None):
        calls.append((Path(model_dir).name, version, interface))
        Path(out_dir).mkdir(parents=True, exist_ok=True)
        target = Path(out_dir) / f"{Path(model_dir).name}.fmu"
        shutil.copy(locate(Path(model_dir).name, version, interface), target)
        return target

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(fmus.cli, "build_fmu", build)
    assert main(command.split()[1:]) == 0
    printed = capsys.readouterr().out.split()
    assert printed == [c.split()[1] for c in comments]
    assert calls == [("TwoMassContact", 1, "co-simulation"),
                     ("TwoMassContact", 1, "model-exchange")]
    kinds = [fmpy.read_model_description(p).coSimulation is not None for p in printed]
    assert kinds == [True, False]


def test_only_prefixed_fmi1_functions_are_exported(tmp_path):
    """FMI 1.0 names its functions ``<modelIdentifier>_fmi...``: the Co-Simulation
    binary exports exactly those of FMI 1.0 Co-Simulation, the Model Exchange binary
    those of Model Exchange (what fmpy's FMU1Slave / FMU1Model load)."""
    nm = shutil.which("nm")
    if nm is None:
        pytest.skip("nm not installed")
    common = {"GetVersion", "SetDebugLogging", "GetReal", "GetInteger", "GetBoolean",
              "GetString", "SetReal", "SetInteger", "SetBoolean", "SetString"}
    wanted = {
        "co-simulation": common | {
            "GetTypesPlatform", "InstantiateSlave", "InitializeSlave", "TerminateSlave",
            "ResetSlave", "FreeSlaveInstance", "SetRealInputDerivatives",
            "GetRealOutputDerivatives", "CancelStep", "DoStep", "GetStatus",
            "GetRealStatus", "GetIntegerStatus", "GetBooleanStatus", "GetStringStatus"},
        "model-exchange": common | {
            "GetModelTypesPlatform", "InstantiateModel", "FreeModelInstance", "SetTime",
            "SetContinuousStates", "CompletedIntegratorStep", "Initialize",
            "GetDerivatives", "GetEventIndicators", "EventUpdate", "GetContinuousStates",
            "GetNominalContinuousStates", "GetStateValueReferences", "Terminate"}}
    for interface, functions in wanted.items():
        with zipfile.ZipFile(locate("TwoMassContact", 1, interface)) as z:
            lib = z.extract("binaries/linux64/TwoMassContact.so", tmp_path / interface)
        out = subprocess.run([nm, "-D", "--defined-only", lib], capture_output=True,
                             text=True, check=True).stdout
        names = {line.split()[-1] for line in out.splitlines() if " T " in line}
        assert names == {f"TwoMassContact_fmi{f}" for f in functions}, interface


def test_what_fmi1_cannot_describe_is_refused_before_compiling(tmp_path):
    """An FMI 3.0 type or an array, an enumeration whose values are not 1, 2, ... (FMI
    1.0 numbers the items) and an unknown interface: one-line ConfigErrors naming the
    file or key and the value; nothing is written."""
    with pytest.raises(ConfigError) as exc:
        build_fmu(CONFORMANCE / "Arrays", tmp_path, 1)
    assert "is FMI 3.0 only; build this model for FMI 3.0" in str(exc.value)
    assert "Arrays/variables.toml" in str(exc.value) and "\n" not in str(exc.value)
    model = tmp_path / "Levels"
    shutil.copytree(CONFORMANCE / "AllTypes", model)
    toml = model / "variables.toml"
    toml.write_text(toml.read_text().replace('Level = ["low", "medium", "high"]',
                                             "Level = { low = 0, medium = 1, high = 2 }"))
    with pytest.raises(ConfigError) as exc:
        build_fmu(model, tmp_path / "out", 1)
    assert str(exc.value) == (f"{toml}: enumerations.Level: FMI 1.0 numbers enumeration "
                              f"items 1, 2, ... in order; build this model for FMI 2.0 or "
                              f"3.0 (got [0, 1, 2])")
    with pytest.raises(ConfigError, match="interface: expected one of co-simulation, "
                                          "model-exchange"):
        build_fmu(MODELS / "LinearODE", tmp_path / "out", 1, "both")
    assert not list((tmp_path / "out").glob("*.fmu")) if (tmp_path / "out").exists() else True


def test_fmi1_calls_of_the_glue(tmp_path):
    """What fmus/README.md "FMI 1.0" says of the calls, through fmpy's low-level classes:
    the getters answer before fmiInitializeSlave from the parameters set so far (x1 =
    x1_0 = 0.5); fmiCancelStep is an Error and fmiGetStatus a Discard (synchronous
    steps); fmiGetStateValueReferences gives the states x1, x2, v1, v2, Fd1, Fd2 (value
    references 10 .. 15); a discrete input set after fmiInitialize is taken by the next
    fmiEventUpdate (Model Exchange has no Event Mode in FMI 1.0)."""
    import ctypes

    from fmpy.fmi1 import FMU1Model, FMU1Slave, fmi1DoStepStatus

    from cosim.fmi import fmu1_calls

    def load(cls, path):
        md = fmpy.read_model_description(str(path))
        unzip = fmpy.extract(str(path), str(tmp_path / cls.__name__))
        iface = md.coSimulation or md.modelExchange
        return cls(guid=md.guid, unzipDirectory=unzip, modelIdentifier=iface.modelIdentifier,
                   instanceName="t")

    cs = load(FMU1Slave, locate("TwoMassContact", 1))
    cs.instantiate()
    cs.setReal([33], [0.5])                       # x1_0
    assert cs.getReal([10]) == [0.5]              # x1, before fmiInitializeSlave
    fmu1_calls.call(cs, "fmiInitializeSlave", (ctypes.c_void_p, ctypes.c_double,
                                               ctypes.c_char, ctypes.c_double),
                    cs.component, 0.0, b"\0", 0.0)
    assert cs.getReal([10]) == [0.5]
    f = cs.dll["TwoMassContact_fmiCancelStep"]
    f.argtypes, f.restype = (ctypes.c_void_p,), ctypes.c_int
    assert f(cs.component) == 3
    status = ctypes.c_int()
    f = cs.dll["TwoMassContact_fmiGetStatus"]
    f.argtypes, f.restype = (ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p), ctypes.c_int
    assert f(cs.component, fmi1DoStepStatus, ctypes.byref(status)) == 2
    cs.terminate()
    cs.freeInstance()

    me = load(FMU1Model, locate("TwoMassContact", 1, "model-exchange"))
    me.instantiate()
    me.setTime(0.0)
    me.initialize()
    vrs = (ctypes.c_uint * 6)()
    me.getStateValueReferences(vrs, 6)
    assert list(vrs) == [10, 11, 12, 13, 14, 15]
    me.terminate()
    me.freeInstance()

    events = load(FMU1Model, build_cached(CONFORMANCE / "EventInput", 1, "model-exchange"))
    events.instantiate()
    events.setTime(0.0)
    events.initialize()
    events.setInteger([1], [5])                   # k, in continuous time
    assert events.getInteger([4]) == [0]          # changes: not yet
    events.eventUpdate()
    assert events.getInteger([4]) == [1]
    events.terminate()
    events.freeInstance()
