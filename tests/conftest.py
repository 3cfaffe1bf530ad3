"""Session fixtures shared by all tests: the plant FMUs (built once into the FMU cache,
as `cosim run` builds them: `fmus.build.locate`), a private trust store, one store of
compiled objects for every FMU cache of the session (``_shared_object_cache``: a test
building into a cache of its own compiles only what changed), and :func:`cli_in_fork`
and :func:`start_cli_in_fork`, the ``cosim`` command line without an interpreter's
start-up.

CPU budget: the default suite (``python -m pytest``) is to cost at most 150 s of CPU on
2 cores, FMU builds of a fresh clone included; it is not there: 315 s of user + sys
at c27c6a7, 266 s at 701a4bf and 232 s at bd6981e (193 user + 40 sys; the per-test
profile 212 s: 119 s in the pytest process, 93 s in its children), FMU and numba caches
empty, on a shared 2-core machine, 2026-12-22 (``/usr/bin/time`` and
``bench/pytest_cpu_profile.py``, which measures each test with its subprocesses;
bench/README.md, "pytest_cpu_profile.py"; the same files cost up to 1.5 times more
from one run to the next under the other engineers' load, so changes are measured file
by file, old and new interleaved).  A fresh clone builds about 70 FMUs (the shared C
core is compiled once: a build is then mostly its model's files and the link) and numba
compiles the master's engine once (about 16 s, in ``_engine_compiled`` at the session's
start).  A new test
should cost well under a second: reuse the session's FMUs (``two_mass_fmu``,
``arm_fmu``, ``build_test_fmu``, ``conformance_fmu``: built once, then cached by
``fmus.build``), call the Python API or :func:`cli_in_fork` (:func:`start_cli_in_fork`
for a command to signal while it runs) rather than a ``cosim`` subprocess (about 1-3 s
of CPU each: numpy, scipy, matplotlib, numba imported anew), and keep one real
subprocess per command-line feature (signals, exit codes, a process's own state).  A
sweep runs serially (``workers=1``) unless its pool is what is tested: its points'
processes are then forked from this one, and inherit the compiled loop where a fixture
loaded it first (``lti_fmu``, ``scenario_sweep``).  Longer end-to-end runs are marked
``slow`` (``python -m pytest -m slow``)."""

from __future__ import annotations

import os
import pathlib
import signal
import sys
import tempfile
from typing import NamedTuple

import pytest

from fmus.build import list_models, locate, object_cache_dir
from forked_cli import exit_with_cli, wait_or_kill


@pytest.fixture(scope="session", autouse=True)
def _private_trust_store(tmp_path_factory):
    """No test reads or writes the user's trust store (``~/.config/cosim``): the whole
    run, its subprocesses included, uses a store of its own (``COSIM_TRUST_DIR``)."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("COSIM_TRUST_DIR", str(tmp_path_factory.mktemp("trust_store")))
        yield


@pytest.fixture(scope="session", autouse=True)
def _session_temporary_directory(tmp_path_factory):
    """The session's temporary files (fmpy's and the test drivers' extracted FMUs, ecos's
    and Dask's scratch folders, those of every subprocess) in a folder of its own under
    pytest's base directory, which pytest removes after three more sessions
    (``TMPDIR`` for the subprocesses, :data:`tempfile.tempdir` here), not in the
    machine's temporary directory, where a full run left about 30 folders behind."""
    folder = tmp_path_factory.mktemp("tmp")
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("TMPDIR", str(folder))
        mp.setattr(tempfile, "tempdir", str(folder))
        yield


@pytest.fixture(scope="session", autouse=True)
def _shared_bytecode_cache(tmp_path_factory):
    """Where ``PYTHONDONTWRITEBYTECODE`` is set (container images often set it), the
    Python subprocesses of the session share one bytecode cache in its temporary folder
    (``PYTHONPYCACHEPREFIX``) instead of compiling every module of cosim, fmus and
    controllers anew at each start (about 0.2 s of CPU each); nothing is written into the
    source tree."""
    if not os.environ.get("PYTHONDONTWRITEBYTECODE"):
        yield
        return
    with pytest.MonkeyPatch.context() as mp:
        mp.delenv("PYTHONDONTWRITEBYTECODE")
        mp.setenv("PYTHONPYCACHEPREFIX", str(tmp_path_factory.mktemp("pycache")))
        yield


@pytest.fixture(scope="session", autouse=True)
def _shared_object_cache():
    """The tests that build into an FMU cache of their own (``COSIM_FMU_CACHE`` in
    tmp_path) share the compiled objects of the session's cache
    (``fmus.build.object_cache_dir``): the same model built again compiles only what
    changed."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("COSIM_FMU_OBJECTS", str(object_cache_dir()))
        yield


@pytest.fixture(scope="session", autouse=True)
def _plants_built(_shared_object_cache):
    """The plants of fmus/ built before any test: a test that runs ``cosim`` on a model
    name then finds them in the cache and sees no ``cosim: building ...`` line (on
    stderr, from the first command that compiles one: tests/master/test_build_notice.py)."""
    for name in list_models():
        for version in (2, 3):
            locate(name, version)


@pytest.fixture(scope="session", autouse=True)
def _engine_compiled(_plants_built):
    """The master's compiled engine in numba's cache before any test (a run of 10 steps
    of scenarios/two_mass_open_loop.toml in this process): a test that compares a
    ``cosim`` subprocess's stderr line by line then never sees the first-use notice
    ``cosim: compiling the master's engine ...``, whichever tests run and in which order
    (a fresh clone pays the compilation, about 16 s of CPU, here instead of in the first
    test that runs the engine)."""
    from cosim.components.kernel import numba_enabled

    if numba_enabled():
        import cosim

        scenario = cosim.load_scenario(pathlib.Path(__file__).parents[1] / "scenarios" /
                                       "two_mass_open_loop.toml", {"simulation.stop": 0.01})
        assert scenario.run().status == "ok"


@pytest.fixture(scope="session")
def two_mass_fmu() -> dict[int, pathlib.Path]:
    """TwoMassContact built from source (or taken from the cache when its sources,
    the toolchain and the compiler are unchanged): ``{2: path, 3: path}``."""
    return {v: locate("TwoMassContact", v) for v in (2, 3)}


@pytest.fixture(scope="session")
def arm_fmu() -> dict[int, pathlib.Path]:
    """ConstrainedArm built from source (or taken from the cache, as TwoMassContact):
    ``{2: path, 3: path}``."""
    return {v: locate("ConstrainedArm", v) for v in (2, 3)}


class ForkedCLI(NamedTuple):
    """The end of :func:`cli_in_fork`'s command: exit code, standard output and error."""

    returncode: int
    stdout: str
    stderr: str


def run_cli_in_fork(argv: list[str], timeout: float = 120.0) -> ForkedCLI:
    """``cosim.cli.main(argv)`` in a process forked from this one, as ``cosim ARGV``
    would run it, without the interpreter's start-up and imports (what pytest loaded is
    inherited): its exit code and what it wrote on its standard output and error (file
    descriptors 1 and 2, C stdio included).  A command that does not end within
    ``timeout`` seconds (a hang) is killed and fails the test."""
    import cosim.scenario  # noqa: F401 - loaded once here, inherited by every fork
    from cosim.cli import build_parser

    build_parser()  # imports every sub-command's module
    with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
        for stream in (sys.stdout, sys.stderr):
            stream.flush()
        pid = os.fork()
        if pid == 0:  # pragma: no cover - the child ends with os._exit
            def prepare():
                os.dup2(out.fileno(), 1)
                os.dup2(err.fileno(), 2)

            exit_with_cli(argv, prepare)
        ready, status = wait_or_kill(pid, timeout)
        assert ready, f"cosim {' '.join(argv)[:200]} did not end within {timeout} s"
        out.seek(0)
        err.seek(0)
        return ForkedCLI(os.waitstatus_to_exitcode(status),
                         out.read().decode("utf-8", "backslashreplace"),
                         err.read().decode("utf-8", "backslashreplace"))


@pytest.fixture(scope="session")
def cli_in_fork():
    """:func:`run_cli_in_fork`: ``cli_in_fork(argv, timeout=120) -> ForkedCLI``
    (``returncode``, ``stdout``, ``stderr``), for the tests of what a command prints
    and returns; signals, start-up and a process's own state need a real ``cosim``
    subprocess."""
    return run_cli_in_fork


class ForkedCommand:
    """A ``cosim`` command running in a fork of the test process (:func:`start_cli_in_fork`),
    driven as a :class:`subprocess.Popen` is: ``pid``, :meth:`poll`, :meth:`send_signal`,
    :meth:`kill`, :meth:`communicate` and ``returncode``."""

    def __init__(self, argv: list[str], env: dict[str, str] | None = None,
                 new_session: bool = False) -> None:
        import cosim.scenario  # noqa: F401 - loaded once here, inherited by every fork
        from cosim.cli import build_parser

        build_parser()  # imports every sub-command's module
        self.argv = argv
        self.returncode: int | None = None
        self._texts: tuple[str, str] | None = None
        self._out = tempfile.TemporaryFile()
        self._err = tempfile.TemporaryFile()
        for stream in (sys.stdout, sys.stderr):
            stream.flush()
        self.pid = os.fork()
        if self.pid == 0:  # pragma: no cover - the child ends with os._exit
            def prepare():
                os.dup2(self._out.fileno(), 1)
                os.dup2(self._err.fileno(), 2)
                os.environ.update(env or {})
                if new_session:  # as Popen(start_new_session=True): a group of its own
                    os.setsid()

            exit_with_cli(argv, prepare)

    def poll(self) -> int | None:
        """The exit code if the command has ended, else None (as ``Popen.poll``)."""
        if self.returncode is None:
            pid, status = os.waitpid(self.pid, os.WNOHANG)
            if pid:
                self.returncode = os.waitstatus_to_exitcode(status)
        return self.returncode

    def send_signal(self, signum: int) -> None:
        """Send ``signum`` to the command's process (unless it has been waited for)."""
        if self.returncode is None:
            os.kill(self.pid, signum)

    def kill(self) -> None:
        """SIGKILL."""
        self.send_signal(signal.SIGKILL)

    def communicate(self, timeout: float = 120.0) -> tuple[str, str]:
        """Wait for the end (a command still running after ``timeout`` seconds, a hang,
        is killed and fails the test: :func:`forked_cli.wait_or_kill`) and return what it
        wrote on its standard output and error."""
        if self.returncode is None:
            ready, status = wait_or_kill(self.pid, timeout)
            self.returncode = os.waitstatus_to_exitcode(status)
            assert ready, f"cosim {' '.join(self.argv)[:200]} did not end within {timeout} s"
        if self._texts is None:
            texts = []
            for f in (self._out, self._err):
                f.seek(0)
                texts.append(f.read().decode("utf-8", "backslashreplace"))
                f.close()
            self._texts = (texts[0], texts[1])
        return self._texts


@pytest.fixture
def start_cli_in_fork():
    """``start_cli_in_fork(argv, env=None, new_session=False) -> ForkedCommand``: ``cosim
    ARGV`` started in a fork of this process (``env`` added to its environment; in a
    session and process group of its own with ``new_session``), for the tests that signal a
    running command or wait for an event of it, as :func:`cli_in_fork` for those that
    only wait for its end; a command left running at the end of the test is killed."""
    started: list[ForkedCommand] = []

    def start(argv: list[str], env: dict[str, str] | None = None,
              new_session: bool = False) -> ForkedCommand:
        started.append(ForkedCommand(argv, env, new_session))
        return started[-1]

    yield start
    for command in started:
        if command.poll() is None:
            command.kill()
            command.communicate()
