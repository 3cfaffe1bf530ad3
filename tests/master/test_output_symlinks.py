"""No symlink in an output folder is followed: a result file's name that is a symlink
to a file elsewhere is replaced by the new file (as ``mv`` does), the file it pointed to
is left as it was."""

import json
import os

import numpy as np
from fmpy.util import read_csv

import cosim
from cosim.atomic import atomic_path, create_new, open_append
from cosim.cli import main

SCENARIO = """
connections = ["src.y -> plant.u"]
[simulation]
stop = 0.05
step = 0.001
[components.src]
source = "constant"
value = 2.0
[components.plant]
fmu = "{fmu}"
parameters = {{ mode = 0 }}
[[plots]]
file = "x.png"
signals = ["plant.x"]
[variants.slow]
"components.src.value" = 1.0
"""

RUN_FILES = ("result.csv", "result.json", "result_slow.csv", "result_slow.json",
             "report.html", "x.png")


def plant_links(out, outside, names):
    """Symlinks ``out/name`` -> ``outside/name`` (a file holding ``precious``)."""
    out.mkdir(parents=True, exist_ok=True)
    outside.mkdir(exist_ok=True)
    for name in names:
        (outside / name).write_text("precious\n")
        os.symlink(outside / name, out / name)


def check_untouched(out, outside, names):
    for name in names:
        assert (outside / name).read_text() == "precious\n", name
        assert not (out / name).is_symlink() and (out / name).is_file(), name


def test_cosim_run_replaces_symlinks_and_leaves_their_targets(build_test_fmu, tmp_path,
                                                              write_scenario):
    sc = write_scenario(SCENARIO.format(fmu=build_test_fmu("StepCrash", 2)))
    out, outside = tmp_path / "out", tmp_path / "elsewhere"
    plant_links(out, outside, RUN_FILES)
    assert main(["run", str(sc), "--out", str(out)]) == 0
    check_untouched(out, outside, RUN_FILES)
    data = read_csv(out / "result.csv")
    np.testing.assert_allclose(data["plant.x"], 2 * data["time"], rtol=1e-12, atol=1e-15)
    assert len(data) == 51 and json.loads((out / "result.json").read_text())["status"] == "ok"
    assert (out / "x.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "<html" in (out / "report.html").read_text()
    assert not [p for p in os.listdir(out) if "tmp" in p]


def test_a_result_written_at_the_end_replaces_a_symlink(build_test_fmu, tmp_path):
    r = cosim.Scenario.from_dict({
        "simulation": {"stop": 0.01, "step": 0.001},
        "components": {"src": {"source": "constant", "value": 2.0}}}).run()
    out, outside = tmp_path / "out", tmp_path / "elsewhere"
    plant_links(out, outside, ["result.csv", "result.json"])
    r.write(out)
    check_untouched(out, outside, ["result.csv", "result.json"])
    assert len(read_csv(out / "result.csv")) == 11


def test_the_temporary_file_never_follows_a_symlink(tmp_path):
    outside = tmp_path / "precious"
    outside.write_text("precious\n")
    os.symlink(outside, tmp_path / "link")
    try:
        create_new(tmp_path / "link")
        raise AssertionError("create_new opened a symlink")
    except FileExistsError:
        pass
    with atomic_path(tmp_path / "link") as tmp:
        assert tmp.stat().st_size == 0 and not tmp.is_symlink() and tmp.parent == tmp_path
        tmp.write_text("new\n")
    assert (tmp_path / "link").read_text() == "new\n" and not (tmp_path / "link").is_symlink()
    assert outside.read_text() == "precious\n"
    with atomic_path(tmp_path / "point.json") as tmp:
        # no reader listing *.json takes a write in progress (or cut short) for a result
        assert tmp.name.startswith(".point.json.") and tmp.suffix == ".tmp"
        assert list(tmp_path.glob("*.json")) == []
        tmp.write_text("{}")
    assert [p.name for p in tmp_path.glob("*.json")] == ["point.json"]


def test_an_appended_log_replaces_a_symlink(tmp_path):
    outside = tmp_path / "precious"
    outside.write_text("precious\n")
    os.symlink(outside, tmp_path / "runs.log")
    with open_append(tmp_path / "runs.log") as f:
        f.write("one\n")
    with open_append(tmp_path / "runs.log") as f:
        f.write("two\n")
    assert (tmp_path / "runs.log").read_text() == "one\ntwo\n"
    assert outside.read_text() == "precious\n" and not (tmp_path / "runs.log").is_symlink()
