"""docs/robustness.md states what its studies measured.

- Every table of the doc (between ``<!-- table:NAME -->`` and ``<!-- /table -->``) is
  the one ``tools/robustness_tables.py`` renders from the committed
  docs/robustness_results.csv, and the doc has every table the tool renders.
- The CSV is consistent (each interval contains its mean; the deterministic ideal lines
  have no spread; every critical value is a period at which the probability rows say
  the criterion held) and the statements of the doc's findings hold on it: each is
  checked here, from the CSV, with the numbers the doc quotes.
- Slow (``python -m pytest -m slow tests/study/test_robustness_docs.py``): the four
  studies, run again into a temporary folder, give the CSV's numbers (to 1e-9, the
  timings aside).
"""

from __future__ import annotations

import math
import pathlib
import re

import pytest

from repo_files import load_script

ROOT = pathlib.Path(__file__).resolve().parents[2]
DOC = (ROOT / "docs" / "robustness.md").read_text()


tables = load_script(ROOT / "tools" / "robustness_tables.py", "robustness_tables")
ROWS = tables.read_results()


def test_the_doc_tables_are_rendered_from_the_committed_results():
    in_doc = tables.doc_tables(DOC)
    rendered = tables.render_tables(ROWS)
    assert set(in_doc) == set(rendered)
    for name, text in rendered.items():
        assert in_doc[name] == text, name
    assert tables.main(["--check"]) == 0


def test_the_results_are_consistent():
    for r in ROWS:
        if r["kind"] == "metric" and r["status"] == "ok":
            assert float(r["low"]) <= float(r["value"]) <= float(r["high"]), r
            assert int(r["n"]) == 8
            if r["variant"].endswith("_ideal"):
                assert r["low"] == r["value"] == r["high"], r
        if r["kind"] == "probability":
            assert 0 <= float(r["low"]) <= float(r["value"]) <= float(r["high"]) <= 1, r
    for r in (r for r in ROWS if r["kind"] == "critical"):
        probs = {float(p["h"]): p for p in _rows("probability", r["study"], variant=r["variant"],
                                                  name=r["name"], disturbance=r["disturbance"])}
        hs = sorted(probs)
        if r["status"] == "none":          # the smallest period fails (the fraction decides
            assert float(probs[hs[0]]["value"]) < 0.9, r     # an undecided point)
            continue
        # the critical value is a period at which the criterion held: a grid value meets
        # it (decided, or undecided with a fraction >= 0.9), every grid value below too
        crit = float(r["value"])
        for h in (h for h in hs if h <= crit * (1 + 1e-9)):
            assert float(probs[h]["value"]) >= 0.9, (r, h)
        if r["status"] == "all":
            assert math.isclose(crit, hs[-1])
        else:
            assert r["status"] == "bracketed" and crit < float(r["high"])
            assert (float(r["high"]) - crit) / crit <= 0.05 + 1e-9     # rtol of the sweeps


def _rows(kind, study, **kw):
    return [r for r in ROWS if r["kind"] == kind and r["study"] == study
            and all(r[k] == v for k, v in kw.items())]


def _metric(study, variant, name, h, disturbance="none"):
    (r,) = [r for r in _rows("metric", study, variant=variant, name=name,
                             disturbance=disturbance) if math.isclose(float(r["h"]), h)]
    return float(r["value"]), float(r["low"]), float(r["high"])


def _critical(study, variant, name, disturbance="none"):
    (r,) = _rows("critical", study, variant=variant, name=name, disturbance=disturbance)
    return r


H = (6.25e-3, 0.0125, 0.025, 0.05, 0.1)


@pytest.mark.slow
@pytest.mark.timeout(7200)
def test_the_studies_rerun_give_the_committed_results(tmp_path, monkeypatch):
    monkeypatch.setenv("CI", "1")
    tables.run_studies(tmp_path, workers=2)
    fresh = [r for s in tables.STUDIES for r in tables.extract(s, tmp_path / s)]
    committed = [r for r in ROWS if r["kind"] != "runs"]
    fresh = [{k: str(v) for k, v in r.items()} for r in fresh if r["kind"] != "runs"]
    assert len(fresh) == len(committed)
    for a, b in zip(fresh, committed, strict=True):
        for k in tables.FIELDS:
            x, y = a[k], b[k]
            if re.fullmatch(r"-?[0-9.]+(e[-+]?\d+)?|nan|inf", x) and x != y:
                assert math.isclose(float(x), float(y), rel_tol=1e-9), (k, a, b)
            else:
                assert x == y, (k, a, b)


J, D, C, L = ("robustness_rascon_jitter", "robustness_rascon_dropouts", "robustness_rascon_cpu",
              "robustness_lian_force_delay")


def test_findings_jitter_and_delay():
    # SMC: below 2e-5 m at every h without timing effects; with them 6.50e-4 m at the
    # shortest period, 0.0253 m at 0.1 s, growing faster than h (0.10 h .. 0.25 h)
    ideal = [_metric(J, "smc_ideal", "max_q6_last5", h)[0] for h in H]
    timed = [_metric(J, "smc", "max_q6_last5", h)[0] for h in H]
    assert max(ideal) < 2e-5
    assert f"{timed[0]:.2e}" == "6.50e-04" and f"{timed[-1]:.3g}" == "0.0253"
    ratio = [m / h for m, h in zip(timed, H, strict=True)]
    assert ratio == sorted(ratio) and 0.095 < ratio[0] < 0.105 and 0.245 < ratio[-1] < 0.255
    c = _critical(J, "smc", "q6_1mm")
    assert c["status"] == "bracketed" and f"{float(c['value']):.3g}" == "0.00743"
    assert _critical(J, "smc_ideal", "q6_1mm")["status"] == "all"
    assert 0.1 / float(c["value"]) > 13
    assert f"{float(_critical(J, 'smc', 'q6_2cm')['value']):.3g}" == "0.062"
    # SMC + H-infinity: a plateau of 9.8-10 mm, never 1 mm; 2 cm up to 0.042 s < SMC's
    plateau = [_metric(J, "hinf_ideal", "max_q6_last5", h)[0] for h in H]
    assert 9.75e-3 <= min(plateau) and max(plateau) <= 1.0e-2
    for v in ("hinf", "hinf_ideal"):
        assert _critical(J, v, "q6_1mm")["status"] == "none"
    assert f"{float(_critical(J, 'hinf', 'q6_2cm')['value']):.3g}" == "0.042"
    assert f"{_metric(J, 'hinf', 'max_q6_last5', 0.1)[0]:.3g}" == "0.0344"
    # disturbed: no line meets a criterion; H-infinity's IAE below SMC's, intervals apart
    for r in _rows("critical", J, disturbance="eq. 39"):
        assert r["status"] == "none"
    for h in H:
        for a, b in (("hinf", "smc"), ("hinf_ideal", "smc_ideal")):
            assert _metric(J, a, "iae_q6", h, "eq. 39")[2] < _metric(J, b, "iae_q6", h, "eq. 39")[1]
    iae = {v: [f"{_metric(J, v, 'iae_q6', h, 'eq. 39')[0]:.3g}" for h in (H[0], H[-1])]
           for v in ("smc", "hinf", "smc_ideal", "hinf_ideal")}
    assert iae == {"smc": ["1.67", "1.86"], "hinf": ["1.16", "1.41"],
                   "smc_ideal": ["1.67", "1.75"], "hinf_ideal": ["1.15", "1.26"]}
    # the delayed loop chatters about half as often
    for v in ("smc", "hinf"):
        for h in H:
            tv = _metric(J, v, "tv_u_per_s", h)[0] / _metric(J, f"{v}_ideal", "tv_u_per_s", h)[0]
            assert 0.45 < tv < 0.75, (v, h, tv)
    assert _rows("runs", J, name="diverged_runs")[0]["value"] == "0"
    assert _rows("runs", J, name="computed")[0]["value"] == "640"


def test_findings_dropouts():
    m = {v: [_metric(D, v, "max_q6_last5", h)[0] for h in H]
         for v in ("smc_bernoulli", "smc_bursty", "hinf_bernoulli", "hinf_bursty")}
    assert [f"{m['smc_bernoulli'][i]:.3g}" for i in (0, -1)] == ["0.00134", "0.0343"]
    assert f"{m['smc_bursty'][0]:.3g}" == "0.0109"
    assert 7.5 < m["smc_bursty"][0] / m["smc_bernoulli"][0] < 8.5
    assert m["smc_bernoulli"][0] / _metric(J, "smc", "max_q6_last5", H[0])[0] > 1.9
    for v in m:
        assert m[v] == sorted(m[v]) or v.endswith("bursty"), v  # grows with h
        assert _critical(D, v, "q6_1mm")["status"] == "none"
    p = _rows("probability", D, variant="smc_bernoulli", name="q6_1mm", disturbance="none")
    (p0,) = [r for r in p if math.isclose(float(r["h"]), H[0])]
    assert [f"{float(p0[k]):.2f}" for k in ("value", "low", "high")] == ["0.38", "0.09", "0.76"]
    crit = {v: _critical(D, v, "q6_2cm") for v in m}
    assert f"{float(crit['smc_bernoulli']['value']):.3g}" == "0.0339"
    assert f"{float(crit['hinf_bernoulli']['value']):.3g}" == "0.025"
    assert f"{float(crit['smc_bursty']['value']):.3g}" == "0.00682"
    assert crit["hinf_bursty"]["status"] == "none"
    for a, b in (("hinf_bernoulli", "smc_bernoulli"), ("hinf_bursty", "smc_bursty")):
        assert f"{_metric(D, a, 'iae_q6', H[0], 'eq. 39')[0]:.3g}" == "1.16"
        assert f"{_metric(D, b, 'iae_q6', H[0], 'eq. 39')[0]:.3g}" == "1.67"
    hb, sb = _metric(D, "hinf_bursty", "iae_q6", 0.1, "eq. 39"), \
        _metric(D, "smc_bursty", "iae_q6", 0.1, "eq. 39")
    assert hb[2] > sb[1]                                  # the intervals overlap at 0.1 s
    assert _rows("runs", D, name="diverged_runs")[0]["value"] == "0"
    assert _rows("runs", D, name="computed")[0]["value"] == "664"


def test_findings_shared_cpu():
    first = [_metric(C, "smc_first", "max_q6_last5_smc", h, "")[0] for h in H]
    second = [_metric(C, "hinf_first", "max_q6_last5_smc", h, "")[0] for h in H]
    assert all(b > a for a, b in zip(first, second, strict=True))  # the waiting loop suffers
    assert [f"{first[0]:.2e}", f"{second[0]:.2e}"] == ["2.98e-04", "4.95e-04"]
    assert [f"{first[2]:.3g}", f"{second[2]:.3g}"] == ["0.00176", "0.00389"]
    assert 1.6 < second[0] / first[0] < 1.7 and 2.1 < second[2] / first[2] < 2.3
    crit = {(v, n): _critical(C, v, n, "") for v in ("smc_first", "hinf_first")
            for n in ("smc_q6_1mm", "hinf_q6_2cm")}
    assert {k: f"{float(r['value']):.3g}" for k, r in crit.items()} == {
        ("smc_first", "smc_q6_1mm"): "0.011", ("hinf_first", "smc_q6_1mm"): "0.00884",
        ("smc_first", "hinf_q6_2cm"): "0.0479", ("hinf_first", "hinf_q6_2cm"): "0.062"}
    both = {v: min(float(crit[(v, n)]["value"]) for n in ("smc_q6_1mm", "hinf_q6_2cm"))
            for v in ("smc_first", "hinf_first")}
    assert both["smc_first"] > both["hinf_first"]
    assert first[0] < _metric(J, "smc", "max_q6_last5", H[0])[0]
    assert _rows("runs", C, name="diverged_runs")[0]["value"] == "0"
    assert _rows("runs", C, name="computed")[0]["value"] == "552"


def test_findings_lian_force_delay():
    rows = _rows("diverged", L)
    assert len(rows) == 6
    for r in rows:
        assert r["value"] == r["n"] == "8"                      # every replicate diverged
        assert 10 <= int(r["low"]) <= int(r["high"]) <= 13
        assert r["low"] == r["high"]                            # at the same sample
    assert {int(r["low"]) for r in rows} == {10, 12, 13}
    assert {r["status"] for r in _rows("critical", L)} == {"none"}
