"""Stored points are reused only when computed by the same code."""

import numpy as np

from cosim.study import load_sweep, provenance
from cosim.study import sweep as sweep_module

#: no test here looks at the sweeps' figures (tests/study/conftest.py)
SWEEP_PLOTS = False


def test_fingerprint_hashes_the_sources(tmp_path, monkeypatch):
    pkg = tmp_path / "fakepkg"
    pkg.mkdir()
    (pkg / "__init__.py").write_text("X = 1\n")
    (pkg / "model.c").write_text("int x;\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.setattr(provenance, "PACKAGES", ("fakepkg",))
    provenance.code_fingerprint.cache_clear()
    try:
        first = provenance.code_fingerprint()
        provenance.code_fingerprint.cache_clear()
        assert provenance.code_fingerprint() == first  # deterministic
        (pkg / "model.c").write_text("int y;\n")  # a C source changed
        provenance.code_fingerprint.cache_clear()
        second = provenance.code_fingerprint()
        (pkg / "notes.txt").write_text("not a source\n")
        provenance.code_fingerprint.cache_clear()
        assert provenance.code_fingerprint() == second  # other files do not count
    finally:
        provenance.code_fingerprint.cache_clear()
    assert len(first) == len(second) == 12 and first != second


def test_points_of_other_code_are_recomputed(loop_sweep, tmp_path, monkeypatch):
    out = tmp_path / "out"
    first = load_sweep(loop_sweep()).run(out, workers=1)
    again = load_sweep(loop_sweep()).run(out, workers=1)
    assert first.n_computed > 0 and again.n_computed == 0  # same code: all reused
    assert again.n_reused == first.n_computed
    monkeypatch.setattr(sweep_module, "code_fingerprint", lambda: "changedcode0")
    changed = load_sweep(loop_sweep()).run(out, workers=1)
    assert changed.n_reused == 0 and changed.n_computed == first.n_computed
    # recomputed by the same (deterministic) code: the same table
    assert [r["status"] for r in changed.rows] == [r["status"] for r in first.rows]
    np.testing.assert_array_equal([r["iae"] for r in changed.rows],
                                  [r["iae"] for r in first.rows])
