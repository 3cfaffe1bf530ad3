"""The README's promises for the main job, checked against what runs: the files of
out/fig5 listed in the quick start, one summary line per run, and the Python snippet
(run shortened with overrides)."""

import pathlib
import re

import cosim
from cosim.cli import main

ROOT = pathlib.Path(__file__).parents[2]
README = (ROOT / "README.md").read_text()
FIG5 = ROOT / "scenarios" / "rascon2012_fig5.toml"


def readme_output_list() -> set[str]:
    """File names of the bullet list after 'It writes, in `out/fig5/`:'."""
    block = README.split("It writes, in `out/fig5/`:", 1)[1].split("\n\n", 2)[1]
    names = set()
    for line in block.splitlines():
        if line.startswith("- "):
            names |= set(re.findall(r"`([\w.]+\.\w+)`", line.split(":")[0]))
    return names


def test_readme_output_list_is_what_cosim_run_writes(tmp_path, capsys):
    assert main(["run", str(FIG5), "--out", str(tmp_path), "--set", "simulation.stop=0.05"]) == 0
    written = {p.name for p in tmp_path.iterdir()}
    assert readme_output_list() == written == {
        "result.csv", "result.json", "result_smc_hinf.csv", "result_smc_hinf.json",
        "rascon2012_fig5.png", "report.html"}
    lines = capsys.readouterr().out.strip().splitlines()    # one summary line per run
    assert [ln.split("]")[0] + "]" for ln in lines] == ["[base]", "[smc_hinf]"]
    example = re.search(r"`(\[base\] .*)`", README).group(1)
    shape = r": ok: \d+ points, t = 0 \.\. [\d.]+, [\d.e-]+ s wall -> "
    assert re.fullmatch(r"\[base\] Rascon et al\. 2012, Fig\. 5: \.\.\." + shape + "out/fig5",
                        example), example
    title = cosim.load_scenario(FIG5).title
    assert title.startswith("Rascon et al. 2012, Fig. 5: ")
    assert re.fullmatch(r"\[base\] " + re.escape(title) + shape + re.escape(str(tmp_path)),
                        lines[0]), lines[0]

def test_readme_python_snippet(tmp_path, monkeypatch):
    block = README.split("From Python:\n\n```python\n", 1)[1].split("```", 1)[0]
    monkeypatch.chdir(tmp_path)
    (tmp_path / "scenarios").symlink_to(ROOT / "scenarios")
    real = cosim.load_scenario
    monkeypatch.setattr(cosim, "load_scenario",
                        lambda path, overrides=None: real(path, {"simulation.stop": 0.05}))
    exec(compile(block, "README.md", "exec"), {})
    assert {p.name for p in (tmp_path / "out" / "fig5").iterdir()} == readme_output_list()
    assert {p.name for p in (tmp_path / "out" / "smc").iterdir()} == {
        "result.csv", "result.json", "rascon2012_fig5_base.png"}
