"""No symlink in a sweep's output folder is followed: its tables, JSON, figures, log,
report and saved runs replace a symlink at their name, the file it pointed to is left
as it was."""

import os
import shutil

from cosim.cli import main

FILES = ("summary.csv", "critical.json", "critical.csv", "refinement.csv", "sweep.json",
         "iae.png", "runs.log", "report.html")


def test_sweep_outputs_replace_symlinks(loop_sweep, tmp_path, capsys):
    path = loop_sweep(num=3, gains="[2.0]")
    out, outside = tmp_path / "out", tmp_path / "elsewhere"
    argv = ["sweep", str(path), "--out", str(out), "--workers", "1", "--save-runs"]
    assert main(argv) == 0
    saved = sorted(out.glob("runs/*/result.csv"))
    assert len(saved) >= 3  # the grid and the refinement runs
    shutil.rmtree(out / "points")  # the points are computed again, their runs saved again
    outside.mkdir()
    links = [*FILES, *(str(p.relative_to(out)) for p in saved)]
    for k, name in enumerate(links):
        target = outside / f"{k}.txt"
        target.write_text("precious\n")
        (out / name).unlink()
        os.symlink(target, out / name)
    assert main(argv) == 0
    for k, name in enumerate(links):
        assert (outside / f"{k}.txt").read_text() == "precious\n", name
        assert not (out / name).is_symlink() and (out / name).stat().st_size > 0, name
    assert (out / "summary.csv").read_text().startswith("index,")
