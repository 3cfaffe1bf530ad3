"""FMUs shipped as C sources (``sources/`` with FMI 2.0's ``<SourceFiles>`` or FMI 3.0's
``buildDescription.xml``) and no binary for this platform: built once into the FMU cache
when loaded (``fmus.source_fmu``), and they run exactly as the FMU built with a binary;
what is missing (sources, a compiler) or broken is said in one message."""

from __future__ import annotations

import logging
import re
import zipfile

import numpy as np
import pytest

from cosim import Scenario
from cosim.errors import BuildError, FMULoadError
from cosim.fmi.fmu_component import FMUComponent
from cosim.fmi.fmu_description import load_fmu_info


def sources_only(src, dst, *, drop=(), patch=None):
    """``dst``: the FMU ``src`` without its binaries (and without the files ``drop``;
    ``patch``: name -> new bytes)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w", zipfile.ZIP_DEFLATED) as zout:
        for item in zin.infolist():
            name = item.filename
            if name.startswith("binaries/") or name in drop:
                continue
            data = (patch or {}).get(name, zin.read(name))
            zout.writestr(item, data)
    return dst


@pytest.fixture(scope="module")
def ball(conformance_fmu):
    """``{2: path, 3: path}`` of the BouncingBall FMU, built in the suite's FMU cache
    (before a test switches to its own empty cache)."""
    return {v: conformance_fmu("BouncingBall", v) for v in (2, 3)}


@pytest.fixture
def fresh_cache(tmp_path, monkeypatch, ball, two_mass_fmu):
    """An empty FMU cache for the builds from sources (the FMUs the tests start from are
    built before, in the suite's cache)."""
    cache = tmp_path / "cache"
    monkeypatch.setenv("COSIM_FMU_CACHE", str(cache))
    return cache


def run_plant(fmu, fmi_version):
    doc = {"simulation": {"stop": 0.5, "step": 1e-3},
           "components": {"force": {"source": "sine", "amplitude": 3.0, "frequency": 0.3,
                                    "offset": 2.0},
                          "plant": {"fmu": str(fmu), "fmi_version": fmi_version}},
           "connections": ["force.y -> plant.u"]}
    return Scenario.from_dict(doc).run()


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_sources_only_fmu_is_built_and_runs_bit_for_bit(tmp_path, fresh_cache, two_mass_fmu,
                                                        fmi_version, caplog):
    """The plant with its binaries removed: built from its sources once (the notice
    says so), cached, and the run equals the run of the FMU with its binary, bit for bit
    (same compiler, same optimisation)."""
    fmu = sources_only(two_mass_fmu[fmi_version], tmp_path / f"TwoMassContact{fmi_version}.fmu")
    with zipfile.ZipFile(fmu) as z:
        assert not any(n.startswith("binaries/") for n in z.namelist())
    with caplog.at_level(logging.INFO, logger="fmus.build.notice"):
        info = load_fmu_info(fmu)
    notices = [r.getMessage() for r in caplog.records  # (other builds may run in threads)
               if r.name == "fmus.build.notice" and fmu.name in r.getMessage()]
    assert notices[0] == (f"building {fmu.name} for this platform from the C sources it "
                          f"ships, first use ...")
    assert info.path != fmu and info.path.is_relative_to(fresh_cache / "from-sources")
    with zipfile.ZipFile(fmu) as z:  # the user's file is untouched
        assert not any(n.startswith("binaries/") for n in z.namelist())
    built = run_plant(fmu, fmi_version)
    original = run_plant(two_mass_fmu[fmi_version], fmi_version)
    assert built.status == original.status == "ok"
    for name in original.data.dtype.names:
        np.testing.assert_array_equal(built[name], original[name], err_msg=name)
    assert np.ptp(original["plant.x2"]) > 0.01   # the plant moved: not a trivial compare
    # a second load in a new process state (the info cache cleared) finds the build
    caplog.clear()
    mtime = info.path.stat().st_mtime_ns
    from cosim.fmi import fmu_description
    fmu_description._cache.clear()
    with caplog.at_level(logging.INFO, logger="fmus.build.notice"):
        again = load_fmu_info(fmu)
    assert again.path == info.path and again.path.stat().st_mtime_ns == mtime
    assert not [r for r in caplog.records
                if r.name == "fmus.build.notice" and fmu.name in r.getMessage()]


def test_listed_source_missing_is_one_message(tmp_path, fresh_cache, ball):
    src = ball[2]
    with zipfile.ZipFile(src) as z:
        model_c = next(n for n in z.namelist() if n == "sources/model.c")
    fmu = sources_only(src, tmp_path / "partial.fmu", drop=(model_c,))
    with pytest.raises(FMULoadError) as exc:
        FMUComponent("plant", fmu)
    assert str(exc.value) == (f"{fmu}: it lists the source file(s) model.c but does not "
                              f"contain them under sources/")


def test_sources_that_do_not_compile_say_so(tmp_path, fresh_cache, ball):
    src = ball[3]
    fmu = sources_only(src, tmp_path / "broken.fmu",
                       patch={"sources/model.c": b"this is not C;\n"})
    with pytest.raises(BuildError) as exc:
        FMUComponent("plant", fmu)
    first = str(exc.value).splitlines()[0]
    assert first.startswith(f"{fmu}: building the binary from its sources failed (")
    assert "model.c" in str(exc.value) and "error" in str(exc.value)


def test_no_compiler_is_one_message(tmp_path, fresh_cache, ball, monkeypatch):
    fmu = sources_only(ball[2], tmp_path / "nocc.fmu")
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path / "empty"))
    with pytest.raises(BuildError) as exc:
        FMUComponent("plant", fmu)
    assert str(exc.value).startswith(f"{fmu}: the FMU ships C sources but no binary for "
                                     f"this platform, and ")
    assert "gcc" in str(exc.value)


def test_the_command_line_says_it_builds(tmp_path, fresh_cache, ball, capsys):
    """What docs/master.md quotes: ``cosim: building NAME.fmu for this platform from the
    C sources it ships, first use ...``, then ``cosim: built NAME.fmu in X s``."""
    from cosim.cli import configure_logging, notices_on_stderr

    fmu = sources_only(ball[3], tmp_path / "Ball.fmu")
    configure_logging(0)
    try:
        with notices_on_stderr():                              # what cosim.cli.main does
            load_fmu_info(fmu)
            err = [line for line in capsys.readouterr().err.splitlines() if "Ball" in line]
    finally:
        configure_logging(0)
    assert err[0] == ("cosim: building Ball.fmu for this platform from the C sources it "
                      "ships, first use ...")
    assert re.fullmatch(r"cosim: built Ball\.fmu in \d+\.\d s", err[1]), err
