"""What libcosim and ecos do with a flat system unpacked into a folder, and with a unit
conversion between two connectors: the cells of the table "Against other tools"
(docs/master.md) that the export tests (archives, no units) and the Loop system (nested,
which both refuse: tests/ssp/test_ssp_other_tools.py) do not show.

The system: the exported loop of tests/ssp/test_ssp_export.py without its linear
transformation (lag1 and lag2 in a loop, a gain reading lag1.x), as the archive, that
archive unpacked into a folder, and that folder with lag1.x declared in m and gain.u in
mm (``ssd:Units``: mm is 0.001 m), which SSP converts: gain.u = 1000 lag1.x.  cosim
applies the conversion (gain.y 1000 times the plain run's); libcosim and ecos run the
folder to the numbers of the archive, bit for bit, and the system with units to the
same numbers: they apply no unit conversion.
"""

from __future__ import annotations

import shutil
import zipfile

import numpy as np
import pytest

import cosim
import ssp_systems as S
from cosim.scenario.ssp_export import PARAMETER_SET, export_ssp
from optional_tools import import_ecospy
from test_ssp_export import loop_doc, run_libcosim

UNITS = """  <ssd:Units>
    <ssc:Unit name="m"><ssc:BaseUnit m="1"/></ssc:Unit>
    <ssc:Unit name="mm"><ssc:BaseUnit m="1" factor="0.001"/></ssc:Unit>
  </ssd:Units>
"""


def with_units(ssd: str) -> str:
    """The exported SSD with lag1.x (and lag2.x) in m and gain.u in mm."""
    out = ssd.replace('<ssd:Connector name="x" kind="output">\n            <ssc:Real/>',
                      '<ssd:Connector name="x" kind="output">\n            <ssc:Real unit="m"/>')
    gain_u = ('<ssd:Connector name="u" kind="input">\n            <ssc:Real{}/>\n'
              '          </ssd:Connector>\n          <ssd:Connector name="y"')
    out = out.replace(gain_u.format(""), gain_u.format(' unit="mm"'))
    out = out.replace("</ssd:System>\n", "</ssd:System>\n" + UNITS)
    assert out.count('unit="m"') == 2 and out.count('unit="mm"') == 1
    return out


@pytest.fixture(scope="module")
def flat(ssp_fmus, tmp_path_factory):
    """``{"ssp": archive, "folder": unpacked, "units": unpacked with units}`` and
    cosim's results of the plain system and of the one with units."""
    base = tmp_path_factory.mktemp("flat")
    scenario = cosim.Scenario.from_dict(loop_doc(ssp_fmus, transformation=False), base_dir=base)
    archive = export_ssp(scenario, base / "loop.ssp").path
    folder = base / "folder"
    with zipfile.ZipFile(archive) as z:
        z.extractall(folder)
    units = base / "units"
    shutil.copytree(folder, units)
    ssd = units / "SystemStructure.ssd"
    ssd.write_text(with_units(ssd.read_text()))
    paths = {"ssp": archive, "folder": folder, "units": units}
    plain = cosim.load_scenario(archive).run(plots=False)
    converted = cosim.load_scenario(ssd).run(plots=False)
    return paths, plain, converted


def test_cosim_converts_the_units(flat):
    _, plain, converted = flat
    assert np.ptp(plain["gain.y"]) > 0.1
    np.testing.assert_array_equal(converted["lag1.x"], plain["lag1.x"])
    np.testing.assert_allclose(converted["gain.y"], 1000.0 * plain["gain.y"], rtol=1e-15, atol=0)


def test_libcosim_runs_a_folder_and_converts_no_units(flat):
    """``CosimExecution.from_ssp_file`` on the folder: the archive's numbers bit for bit;
    on the folder with units: the same numbers (gain.y not 1000 times larger)."""
    paths, plain, _ = flat
    archive = run_libcosim(paths["ssp"])
    np.testing.assert_allclose(archive[:, 2], plain["gain.y"][:-1], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(run_libcosim(paths["folder"]), archive)
    np.testing.assert_array_equal(run_libcosim(paths["units"]), archive)


def run_ecos(path):
    ecospy = import_ecospy()
    ecospy.EcosLib.set_log_level("off")
    sim = ecospy.EcosSimulation(ssp_path=str(path), step_size=S.STEP)
    try:
        sim.init(parameter_set=PARAMETER_SET)
        got = np.empty((round(S.STOP / S.STEP), 3))
        for k in range(len(got)):
            sim.step()
            got[k] = [sim.get_real(n) for n in ("lag1::x", "lag2::x", "gain::y")]
        sim.terminate()
    finally:
        sim.free()
    return got


def test_ecos_runs_a_folder_and_converts_no_units(flat):
    """``EcosSimulation(ssp_path=folder)``: the archive's numbers bit for bit; with units:
    the same numbers."""
    paths, plain, _ = flat
    archive = run_ecos(paths["ssp"])
    np.testing.assert_allclose(archive[:, 2], plain["gain.y"][1:], rtol=0, atol=1e-12)
    np.testing.assert_array_equal(run_ecos(paths["folder"]), archive)
    np.testing.assert_array_equal(run_ecos(paths["units"]), archive)
