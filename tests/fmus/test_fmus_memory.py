"""Instantiate/free cycles leave memory flat: RSS through fmpy, and valgrind on a C
driver that dlopens the FMU binary (no leak reported)."""

import os
import shutil
import subprocess
import zipfile

import pytest

from fmus.build import FMUS_DIR, find_compiler
from fmus.spec import load_spec
from fmus_driver import Driver


def _rss_bytes() -> int:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def _cycle(d):
    """Instantiate, initialize, step, take/free a state, free the instance (raw calls)."""
    d.instantiate()
    d.setup()
    d.step(0.0, 0.01)
    state = d.get_state()
    d.serialize(state)
    d.free_state(state)
    if d.version == 2:
        d.fmu.fmi2FreeInstance(d.fmu.component)
    else:
        d.fmu.fmi3FreeInstance(d.fmu.component)


@pytest.mark.parametrize("version", [2, 3])
def test_rss_flat_over_instantiate_free_cycles(two_mass_fmu, version):
    """3,000 cycles (each instance plus a state is > 1 kB): RSS grows by less than 1 MB."""
    d = Driver(two_mass_fmu[version])
    try:
        if version == 2:
            d.fmu.fmi2FreeInstance(d.fmu.component)
        else:
            d.fmu.fmi3FreeInstance(d.fmu.component)
        for _ in range(300):  # warm up allocator and ctypes caches
            _cycle(d)
        before = _rss_bytes()
        for _ in range(3000):
            _cycle(d)
        growth = _rss_bytes() - before
        assert growth < 1_000_000, f"RSS grew by {growth} bytes over 3000 cycles"
        d.instantiate()
    finally:
        d.close()


_HARNESS = r"""
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <stdarg.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c,
                   fmi2String m, ...) { (void)e; (void)n; (void)s; (void)c; (void)m; }

#define LOAD(name) name##TYPE *name = (name##TYPE *)dlsym(h, #name); if (!name) return 2
int main(int argc, char **argv)
{
    void *h = dlopen(argv[1], RTLD_NOW);
    fmi2CallbackFunctions cb = {logger, calloc, free, NULL, NULL};
    fmi2ValueReference vr_m1 = 20, vr_bad = 999;
    fmi2Real x = -1.0;
    int i;
    (void)argc;
    if (!h) return 1;
    {
    LOAD(fmi2Instantiate); LOAD(fmi2FreeInstance); LOAD(fmi2SetupExperiment);
    LOAD(fmi2EnterInitializationMode); LOAD(fmi2ExitInitializationMode); LOAD(fmi2DoStep);
    LOAD(fmi2GetFMUstate); LOAD(fmi2SetFMUstate); LOAD(fmi2FreeFMUstate); LOAD(fmi2SetReal);
    LOAD(fmi2GetReal); LOAD(fmi2Terminate);
    for (i = 0; i < 1000; i++) {
        fmi2FMUstate s = NULL;
        fmi2Component c = fmi2Instantiate("leak", fmi2CoSimulation, argv[2], "", &cb, 0, 0);
        if (!c) return 3;
        fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0);
        fmi2EnterInitializationMode(c);
        if (i % 2) fmi2SetReal(c, &vr_m1, 1, &x);          /* invalid: rejected later */
        fmi2GetReal(c, &vr_bad, 1, &x);                    /* bad value reference */
        if (fmi2ExitInitializationMode(c) == fmi2OK) {
            fmi2DoStep(c, 0.0, 0.05, 1);
            fmi2GetFMUstate(c, &s);
            fmi2DoStep(c, 0.05, 0.05, 1);
            fmi2SetFMUstate(c, s);
            fmi2FreeFMUstate(c, &s);
            fmi2Terminate(c);
        }
        fmi2FreeInstance(c);
    }
    }
    dlclose(h);
    return 0;
}
"""


_HARNESS3 = r"""
#include <dlfcn.h>
#include <stdlib.h>
#include "fmi3Functions.h"

static void logger(fmi3InstanceEnvironment e, fmi3Status s, fmi3String c, fmi3String m)
{ (void)e; (void)s; (void)c; (void)m; }

#define LOAD(name) name##TYPE *name = (name##TYPE *)dlsym(h, #name); if (!name) return 2
int main(int argc, char **argv)
{
    void *h = dlopen(argv[1], RTLD_NOW);
    fmi3ValueReference vr_m1 = 20, vr_bad = 999;
    fmi3Float64 x = -1.0;
    fmi3Boolean b1, b2, b3;
    fmi3Float64 last;
    int i;
    (void)argc;
    if (!h) return 1;
    {
    LOAD(fmi3InstantiateCoSimulation); LOAD(fmi3FreeInstance); LOAD(fmi3EnterInitializationMode);
    LOAD(fmi3ExitInitializationMode); LOAD(fmi3DoStep); LOAD(fmi3GetFMUState);
    LOAD(fmi3SetFMUState); LOAD(fmi3FreeFMUState); LOAD(fmi3SetFloat64); LOAD(fmi3GetFloat64);
    LOAD(fmi3SerializedFMUStateSize); LOAD(fmi3SerializeFMUState);
    LOAD(fmi3DeserializeFMUState); LOAD(fmi3Terminate);
    for (i = 0; i < 1000; i++) {
        fmi3FMUState s = NULL, s2 = NULL;
        unsigned char buf[4096];
        size_t n = 0;
        fmi3Instance c = fmi3InstantiateCoSimulation("leak", argv[2], "", 0, 0, 0, 0, NULL, 0,
                                                     NULL, logger, NULL);
        if (!c) return 3;
        fmi3EnterInitializationMode(c, 0, 0.0, 0.0, 0, 0.0);
        if (i % 2) fmi3SetFloat64(c, &vr_m1, 1, &x, 1);
        fmi3GetFloat64(c, &vr_bad, 1, &x, 1);
        if (fmi3ExitInitializationMode(c) == fmi3OK) {
            fmi3DoStep(c, 0.0, 0.05, 1, &b1, &b2, &b3, &last);
            fmi3GetFMUState(c, &s);
            fmi3SerializedFMUStateSize(c, s, &n);
            if (n <= sizeof buf && fmi3SerializeFMUState(c, s, buf, n) == fmi3OK)
                fmi3DeserializeFMUState(c, buf, n, &s2);
            fmi3DoStep(c, 0.05, 0.05, 1, &b1, &b2, &b3, &last);
            fmi3SetFMUState(c, s2 ? s2 : s);
            fmi3FreeFMUState(c, &s);
            fmi3FreeFMUState(c, &s2);
            fmi3Terminate(c);
        }
        fmi3FreeInstance(c);
    }
    }
    dlclose(h);
    return 0;
}
"""


@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind not installed")
@pytest.mark.parametrize("version", [2, 3])
def test_valgrind_reports_no_leak(two_mass_fmu, tmp_path, version):
    """1,000 instantiate / initialize / step / state / free cycles (half with an invalid
    parameter, all with a bad value reference) under valgrind: no error, no leak."""
    from pathlib import Path

    import fmpy
    headers = Path(fmpy.__file__).parent / "c-code"
    folder = "linux64" if version == 2 else "x86_64-linux"
    with zipfile.ZipFile(two_mass_fmu[version]) as z:
        z.extract(f"binaries/{folder}/TwoMassContact.so", tmp_path)
    lib = tmp_path / f"binaries/{folder}/TwoMassContact.so"
    (tmp_path / "harness.c").write_text(_HARNESS if version == 2 else _HARNESS3)
    cc = find_compiler().command
    subprocess.run([*cc, "-std=c99", "-O0", "-g", f"-I{headers}", str(tmp_path / "harness.c"),
                    "-o", str(tmp_path / "harness"), "-ldl"], check=True)
    token = load_spec(FMUS_DIR / "TwoMassContact").token
    res = subprocess.run(["valgrind", "--leak-check=full", "--error-exitcode=9",
                          "--errors-for-leak-kinds=definite,indirect,possible",
                          str(tmp_path / "harness"), str(lib), token],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-3000:]
    assert "ERROR SUMMARY: 0 errors" in res.stderr
    assert "definitely lost: 0 bytes" in res.stderr or "no leaks are possible" in res.stderr
