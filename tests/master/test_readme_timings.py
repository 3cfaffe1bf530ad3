"""The timings the README states are the ones `python bench/bench_readme_timings.py`
recorded in bench/readme_timings.json (CPU and wall time, the load average around each),
on the machine the README names: a timing in the docs is a measurement with its
conditions, never a guess (the test does not time anything itself: it cannot depend on
this machine's speed)."""

import json
import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).parents[2]
README = (ROOT / "README.md").read_text()
RECORD = json.loads((ROOT / "bench" / "readme_timings.json").read_text())

#: entry of the record -> the README table row that states its time (a text in the row)
ROWS = {
    "rascon2012_quick_sweep": "cosim sweep scenarios/rascon2012_sample_rate_quick.toml",
    "rascon2012_full_sweep": "cosim sweep scenarios/rascon2012_sample_rate.toml",
    "lian1998_fig2_4": "cosim run scenarios/lian1998_fig2_4.toml",
    "lian1998_quick_sweep": "cosim sweep scenarios/lian1998_sample_rate_quick.toml",
    "gallery": "python -m cosim.cli.gallery",
}


def seconds(x: float) -> str:
    """As the README writes a measured time: 0.1 s below 10 s, else whole seconds."""
    return f"{x:.1f}" if x < 10 else f"{x:.0f}"


def phrase(entry: dict) -> str:
    """``"14 s of CPU, 29 s wall at load 4-5"``."""
    low, high = sorted(round(entry[k]) for k in ("load_before", "load_after"))
    load = f"{low}" if low == high else f"{low}-{high}"
    return f"{seconds(entry['cpu_s'])} s of CPU, {seconds(entry['wall_s'])} s wall at load {load}"


def _row(text: str) -> str:
    rows = [line for line in README.splitlines() if line.startswith("|") and f"`{text}" in line]
    assert len(rows) == 1, (text, rows)
    return rows[0]


def test_helpers():
    assert seconds(4.09) == "4.1" and seconds(188.37) == "188"
    assert phrase({"cpu_s": 13.68, "wall_s": 28.74, "load_before": 3.9,
                   "load_after": 4.91}) == "14 s of CPU, 29 s wall at load 4-5"
    assert phrase({"cpu_s": 4.09, "wall_s": 9.73, "load_before": 3.71,
                   "load_after": 3.9}) == "4.1 s of CPU, 9.7 s wall at load 4"


@pytest.mark.parametrize("name", sorted(ROWS))
def test_each_timed_row_states_the_recorded_measurement(name):
    entry = RECORD["entries"][name]
    assert phrase(entry) in _row(ROWS[name]), (phrase(entry), _row(ROWS[name]))


def test_the_full_lian_study_in_the_quick_studys_row():
    entry = RECORD["entries"]["lian1998_full_sweep"]
    row = _row(ROWS["lian1998_quick_sweep"])
    assert "`lian1998_sample_rate.toml`: the full study, 67 runs, " + phrase(entry) in row


def test_the_summary_line_example_is_the_recorded_one():
    """The quick start's example summary line of `cosim run rascon2012_fig5.toml` carries
    the wall time the base run printed when measured, and the command's total is stated."""
    entry = RECORD["entries"]["rascon2012_fig5"]
    example = re.search(r"`(\[base\] .*)`", README).group(1)
    assert example.endswith(f", {entry['runs_wall_s']['base']:.3g} s wall -> out/fig5")
    assert f"(both runs, the figure and the report: {phrase(entry)}" in " ".join(README.split())


def test_the_first_run_after_installing_is_the_recorded_one():
    """The main job's first run, numba's cache empty (the engine compiled), as recorded."""
    entry = RECORD["entries"]["rascon2012_fig5_first_run"]
    assert entry["command"] == RECORD["entries"]["rascon2012_fig5"]["command"]
    assert (f"(`cosim: compiling the master's engine for this machine ...`): for the command "
            f"above {phrase(entry)} with an empty numba cache;") in " ".join(README.split())


def test_the_readme_names_the_machine_of_the_record():
    machine = RECORD["machine"]
    text = " ".join(README.split())
    assert (f"measured on a {machine['cores']}-core {machine['cpu_model']} "
            f"(`nproc`: {machine['cores']})") in text
    assert "`python bench/bench_readme_timings.py`" in text
    assert "`bench/readme_timings.json`" in text
