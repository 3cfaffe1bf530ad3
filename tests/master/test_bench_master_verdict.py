"""bench/bench_master.py compares like with like: whole steps with whole steps, overheads
over the raw ctypes floor with overheads, for both of the master's paths (issue: its
old "target met" line compared the master's overhead with ecos's whole step)."""

from __future__ import annotations

import pathlib

from repo_files import load_script

ROOT = pathlib.Path(__file__).resolve().parents[2]


def _bench():
    return load_script(ROOT / "bench" / "bench_master.py", "bench_master_under_test")


def _row(us: float) -> dict[str, float]:
    return {"us": us, "cpu_us": us, "run_ms": 1.0, "x2": 0.3}


def test_both_master_paths_are_contenders_and_checked_against_the_path_that_ran():
    bench = _bench()
    labels = [label for label, *_ in bench.CONTENDERS]
    assert bench.MASTER in labels and bench.MASTER_PY in labels
    # the compiled contender asks for the compiled loop, the Python one for the Python loop
    by_label = {label: fns for label, *fns in bench.CONTENDERS}
    assert by_label[bench.MASTER][1] is bench.master_compiled_b
    assert by_label[bench.MASTER_PY][1] is bench.master_python_b


def test_the_target_compares_whole_steps_not_an_overhead_with_a_whole_step():
    bench = _bench()
    # master whole step 12 us, floor 8 us (overhead 4 us), ecos whole step 10 us: the old
    # verdict (overhead 4 <= ecos 10) said MET; whole step against whole step is NOT MET
    b = {bench.MASTER: _row(12.0), bench.MASTER_PY: _row(9.0), bench.RAW: _row(8.0),
         bench.HAND: _row(11.0), bench.PEERS[0]: _row(10.0), bench.PEERS[1]: _row(40.0)}
    text = bench._verdict({}, b)
    assert (f"wall: target (b) {bench.MASTER}, whole step 12.0 us <= ecos whole step "
            f"10.0 us: NOT MET") in text
    assert (f"wall: target (b) {bench.MASTER_PY}, whole step 9.0 us <= ecos whole step "
            f"10.0 us: MET") in text
    # overheads against overheads: the master's 4.0 and ecos's 2.0 over the same floor
    assert f"wall (b) {bench.MASTER}: 12.0 us/step whole step vs ecos 10.0 us (x0.83)" in text
    assert "overhead over the raw floor 4.0 us" in text
    assert f"wall (b) {bench.PEERS[0]}: overhead over the raw floor 2.0 us" in text
    assert f"wall (b) {bench.PEERS[1]}: overhead over the raw floor 32.0 us" in text
