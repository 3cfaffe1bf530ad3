"""Conformance: FMI 3 arrays beyond fixed-size ports (issue 19, item 7): an array state in
Model Exchange (nx counts elements), arrays sized by a structural parameter (ports,
recorded, the size from its start value), inputs/outputs that are no ports named in a
warning at load, and ``cosim scenario new`` on FMUs with array start values."""

from __future__ import annotations

import logging
import re
import tomllib

import fmpy
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from cosim.errors import ConfigError, FMULoadError
from cosim.fmi.fmu_component import FMUComponent
from cosim.fmi.fmu_description import load_fmu_info
from cosim.fmi.fmu_me import MEComponent
from cosim.master import Connection, Master, MasterOptions
from fmu_edits import edit_description

#: ArrayState's equations, written again here: der(x) = A x + B u, x(0) = x0
A = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [-6.0, -11.0, -6.0]])
B = np.array([0.0, 0.0, 1.0])
X0 = np.array([1.0, 0.0, 0.0])


def test_array_state_model_exchange_matches_fmpy_solve_ivp_and_the_exact_solution(
        conformance_fmu):
    """An FMI 3 state x of size 3 (``der(x)`` of dimensions [3]; GetContinuousStates
    failed: 'Expected nx=3 but was 1'): the Model Exchange run (scipy DOP853, rtol 1e-10)
    equals the exact solution x(t) = e^(At) x0 + A^-1 (e^(At) - I) B u to 1e-9,
    ``fmpy.simulate_fmu(fmi_type="ModelExchange")`` (CVode, rtol 1e-10) to 1e-7 and a
    solve_ivp of the same equations written here to 1e-9; Co-Simulation (the embedded
    solver, rel_tol 1e-8) to 1e-7."""
    path = conformance_fmu("ArrayState", 3)
    u = 0.5
    opts = MasterOptions(stop=2.0, step=0.1)
    me = MEComponent("p", path, start={"u": u},
                     integrator={"method": "DOP853", "rtol": 1e-10, "atol": 1e-12})
    assert me._nx == 3 and me.output_names == ("x[1]", "x[2]", "x[3]")
    r = Master([me], [], opts).run().data
    cs = Master([FMUComponent("p", path, start={"u": u})], [], opts).run().data
    t = r["time"]
    got = np.column_stack([r[f"p.x[{i}]"] for i in (1, 2, 3)])
    exact = np.array([expm(A * tk) @ X0 + np.linalg.solve(A, (expm(A * tk) - np.eye(3)) @ B)
                      * u for tk in t])
    np.testing.assert_allclose(got, exact, rtol=0, atol=1e-9)
    ivp = solve_ivp(lambda _, x: A @ x + B * u, (0.0, 2.0), X0, t_eval=t, method="DOP853",
                    rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(got, ivp.y.T, rtol=0, atol=1e-9)
    ref = fmpy.simulate_fmu(str(path), fmi_type="ModelExchange", stop_time=2.0,
                            output_interval=0.1, start_values={"u": u},
                            relative_tolerance=1e-10)
    np.testing.assert_allclose(ref["time"], t, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got, ref["x"], rtol=0, atol=1e-7)
    np.testing.assert_allclose(np.column_stack([cs[f"p.x[{i}]"] for i in (1, 2, 3)]), exact,
                               rtol=0, atol=1e-7)


def test_arrays_sized_by_a_structural_parameter_are_ports_and_recorded(conformance_fmu):
    """SizedArrays declares u, y and c with ``<Dimension valueReference=...>`` naming the
    structural parameter n (start 3), as Dymola and OpenModelica write them: u[1..3] and
    y[1..3] are ports, recorded; y = g u + c exactly, z = t sum(u) (to 1e-9), in
    Co-Simulation and Model Exchange; the array parameter c takes a list of n values; an
    output array connects as a whole to an input array of another instance."""
    path = conformance_fmu("SizedArrays", 3)
    md = load_fmu_info(path).md
    u_var = next(v for v in md.modelVariables if v.name == "u")
    assert u_var.dimensions[0].start is None and u_var.dimensions[0].valueReference == 1
    u = [1.0, 2.0, 4.0]
    c = [0.5, -0.25, 0.125]
    for cls in (FMUComponent, MEComponent):
        p = cls("p", path, start={"u": u}, parameters={"g": 0.5, "c": c})
        assert p.input_names == ("u[1]", "u[2]", "u[3]")
        assert p.output_names == ("y[1]", "y[2]", "y[3]", "z")
        assert p.port_arrays["y"] == ((3,), ("y[1]", "y[2]", "y[3]"))
        r = Master([p], [], MasterOptions(stop=1.0, step=0.1)).run().data
        for i in range(3):
            np.testing.assert_array_equal(r[f"p.y[{i + 1}]"], 0.5 * u[i] + c[i])
        np.testing.assert_allclose(r["p.z"], r["time"] * sum(u), rtol=0, atol=1e-9)
    # connected as a whole (a.y -> b.u, element by element): b.y = g (g u + c) + c
    a = FMUComponent("a", path, start={"u": u})
    b = FMUComponent("b", path)
    r = Master([a, b], [Connection("a", "y", "b", "u")], MasterOptions(stop=0.2, step=0.1)).run()
    c0 = [0.5, 0.25, 0.125]
    for i in range(3):
        np.testing.assert_array_equal(r.data[f"b.y[{i + 1}]"], 2 * (2 * u[i] + c0[i]) + c0[i])


def test_a_structural_parameter_takes_its_start_value_only(conformance_fmu, tmp_path):
    """The ports are sized by the structural parameter's start value: the same value
    given in the scenario is accepted, another is one line naming the key, the value and
    the arrays it sizes; after initialization its value is checked against the sizes
    (a description whose start is not the binary's value is a one-line FMULoadError)."""
    path = conformance_fmu("SizedArrays", 3)
    FMUComponent("p", path, parameters={"n": 3})
    with pytest.raises(ConfigError) as exc:
        FMUComponent("p", path, parameters={"n": 4})
    assert str(exc.value) == (
        "components.p.parameters.n: 'n' is a structural parameter (the size of u, y): only "
        "its start value 3 is supported (the ports are sized by it; structural parameters "
        "are not set in Configuration Mode) (got 4)")

    def two(text):
        text = text.replace('causality="structuralParameter" variability="fixed" start="3"',
                            'causality="structuralParameter" variability="fixed" start="2"')
        return text.replace('start="1 0 0"', 'start="1 0"')

    p = FMUComponent("p", edit_description(path, tmp_path / "two.fmu", two))
    assert p.input_names == ("u[1]", "u[2]")
    with pytest.raises(FMULoadError) as err:
        p.setup(0.0)
    assert "the structural parameter 'n' is 3 after initialization, not its start value 2 " \
           "by which u, y were sized" in str(err.value) and "\n" not in str(err.value)


def test_variables_left_out_of_the_ports_are_named_in_a_warning(conformance_fmu, tmp_path,
                                                                caplog):
    """An output that cannot be a port (here an array of String: the Texts FMU's
    description edited) is not silently missing from the results: one WARNING at load
    names the FMU and the variable."""
    def array_of_strings(text):
        return re.sub(r'(<String name="s_out"[^>]*?)\s*/>', r'\1><Dimension start="2"/>'
                      r'</String>', text, count=1)

    path = edit_description(conformance_fmu("Texts", 3), tmp_path / "texts.fmu",
                             array_of_strings)
    with caplog.at_level(logging.WARNING, logger="cosim.fmi.fmu_description"):
        info = load_fmu_info(path)
    assert "s_out" not in info.outputs
    records = [r for r in caplog.records if r.name == "cosim.fmi.fmu_description"]
    assert len(records) == 1 and records[0].levelno == logging.WARNING
    assert records[0].getMessage() == (
        f"the FMU {path}: not ports, so neither connected nor recorded: output "
        f"'s_out' (an array of String)")


def _uncommented(text: str, names: tuple[str, ...]) -> str:
    """The skeleton with the commented lines of ``names`` made settings."""
    for n in names:
        text = re.sub(rf"^# ({re.escape(n)} = )", r"\1", text, flags=re.M)
    return text


def test_scenario_new_on_fmus_with_arrays_writes_a_scenario_that_runs(conformance_fmu,
                                                                      tmp_path, cli_in_fork):
    """``cosim scenario new --fmu`` on FMUs whose start values are arrays ('1 0 0' in the
    model description; it crashed: could not convert string to float): the array
    parameters and inputs are TOML lists; made settings, the scenario loads and runs
    (SizedArrays through the command line, Arrays from Python)."""
    import cosim
    from cosim.scenario.skeleton import scenario_skeleton

    sized = tmp_path / "sized.toml"
    proc = cli_in_fork(["scenario", "new", "--fmu", str(conformance_fmu("SizedArrays", 3)),
                        "--out", str(sized)], timeout=300)
    assert proc.returncode == 0, proc.stderr
    text = sized.read_text()
    assert "# c = [0.5, 0.25, 0.125]" in text and "# u = [1.0, 0.0, 0.0]" in text
    text = _uncommented(text, ("n", "c", "u")).replace("c = [0.5, 0.25, 0.125]",
                                                       "c = [1.0, 2.0, 3.0]")
    sized.write_text(text)
    r = cosim.load_scenario(sized).run()
    assert r.status == "ok"
    np.testing.assert_array_equal(r.data["plant.y[1]"], 2.0 * 1.0 + 1.0)
    np.testing.assert_array_equal(r.data["plant.y[3]"], 3.0)
    fixed = tmp_path / "arrays.toml"
    text = scenario_skeleton(conformance_fmu("Arrays", 3), fixed)
    assert "# A = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]" in text
    fixed.write_text(_uncommented(text, ("A", "b", "u", "M")))
    assert tomllib.loads(fixed.read_text())["components"]["plant"]["start"]["u"] == [
        1.0, 2.0, 3.0]
    r = cosim.load_scenario(fixed).run()
    assert r.status == "ok"
    np.testing.assert_array_equal(r.data["plant.y[1]"], 1 * 1 + 2 * 2 + 3 * 3 + 0.5)
