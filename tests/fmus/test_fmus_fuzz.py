"""A bounded, seeded fuzz test: random FMI call sequences on the plant (FMI 2 and 3,
Co-Simulation and Model Exchange) in a worker process, so that a crash or a hang is a
failed test, not a dead or hung pytest.  The longer campaign is
``bench/fuzz_fmus.py``."""

import pytest

from fmus_fuzz import run_campaign


def test_random_call_sequences_neither_crash_hang_nor_return_nan_with_ok(two_mass_fmu):
    r = run_campaign(two_mass_fmu, sequences=60, seed=12, timeout=10.0)
    assert r.sequences == 60 and r.calls > 1000, r.summary()
    assert r.errors > 100, "the sequences must reach the FMU's error paths"
    assert (r.crashes, r.hangs, r.nan_with_ok, r.wrong_ok, r.harness_errors) == \
        (0, 0, 0, 0, 0), f"{r.summary()}; {r.examples}"


def test_the_campaign_counts_a_damaged_state_accepted_as_a_wrong_ok(two_mass_fmu,
                                                                    monkeypatch):
    """The same sequences on an FMU that takes any bytes as a state (the self-test's
    stand-in for one without a checksum): the damaged states it accepts are counted."""
    monkeypatch.setenv("COSIM_FUZZ_SELFTEST", "accept:all")
    r = run_campaign(two_mass_fmu, sequences=60, seed=12, timeout=10.0)
    assert r.sequences == 60 and r.harness_errors == 0, r.summary()
    assert r.wrong_ok >= 1, r.summary()
    assert any("wrong OK: a state with" in e for e in r.examples), r.examples


@pytest.mark.parametrize("fault,field", [("crash", "crashes"), ("hang", "hangs")])
def test_the_campaign_counts_a_crash_or_a_hang_and_goes_on(two_mass_fmu, monkeypatch,
                                                           fault, field):
    """The detection itself: a worker that aborts or stops answering on one sequence is
    counted once, and a new worker runs the remaining sequences."""
    monkeypatch.setenv("COSIM_FUZZ_SELFTEST", f"{fault}:1")
    r = run_campaign(two_mass_fmu, sequences=3, seed=0, timeout=2.0)
    assert r.sequences == 3 and getattr(r, field) == 1, r.summary()
    assert r.crashes + r.hangs == 1
    assert r.examples == [f"seed 1: {fault}"]
