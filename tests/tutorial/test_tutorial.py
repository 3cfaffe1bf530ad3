"""docs/tutorial.md, executed as a user runs it: every command and code block, in order,
in a temporary folder outside the repository, against the package installed from a copy
of the repository into a fresh virtual environment (not the source tree).

Conventions of the page (kept simple so that it reads as a normal tutorial):

- a ```sh block is run line by line by bash in the tutorial folder (``&`` starts a
  background process; they are stopped at the end); its first block,
  ``python -m pip install .``, is run from a copy of the repository's files, with
  ``--no-deps --no-build-isolation`` (the dependencies come from the test's own
  environment through a ``.pth`` file: no network);
- a ```python or ```toml block with ``file=NAME`` is written to ``NAME``; the edited
  scenario is first compared with the one ``cosim scenario new`` generated: they differ
  in exactly the two lines the page says to edit;
- any other ```python block is run as a script by the environment's python;
- a ```text block right after a block is its expected standard output: ``...`` on a
  line of its own stands for any lines, within a line for any text.

The Dask section (a scheduler and workers started from the command line, a
LocalCluster) is marked slow.  The port 8786 of the page is replaced by a free port.
"""

from __future__ import annotations

import difflib
import os
import pathlib
import re
import shutil
import signal
import socket
import subprocess
import sys
import sysconfig

import numpy as np
import pytest
from scipy.linalg import expm

ROOT = pathlib.Path(__file__).resolve().parents[2]
PAGE = ROOT / "docs" / "tutorial.md"
_FENCE = re.compile(r"^```(\w+)([^\n]*)\n(.*?)^```\s*$", re.M | re.S)
_HEADING = re.compile(r"^## (\d+)\.", re.M)


def blocks() -> list[dict]:
    """The fenced blocks of the page: lang, options, text, section number, expected output."""
    text = PAGE.read_text()
    sections = [(m.start(), int(m.group(1))) for m in _HEADING.finditer(text)]
    out: list[dict] = []
    for m in _FENCE.finditer(text):
        section = max([n for pos, n in sections if pos < m.start()], default=0)
        lang, opts, body = m.group(1), m.group(2).strip(), m.group(3)
        if lang == "text":
            assert out and out[-1]["expected"] is None, f"text block without a command: {body}"
            out[-1]["expected"] = body
            continue
        out.append({"lang": lang, "opts": opts, "body": body, "section": section,
                    "expected": None})
    return out


def matches(expected: str, actual: str) -> bool:
    """Whether ``actual`` fits ``expected`` (``...``: any lines / any text in a line)."""
    parts = []
    for line in expected.splitlines():
        if line == "...":
            parts.append(r"(?:[^\n]*\n)*?")
        else:
            parts.append(re.escape(line).replace(r"\.\.\.", r"[^\n]*") + r"\n")
    return re.fullmatch("".join(parts), actual if actual.endswith("\n") else actual + "\n") \
        is not None


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _repo_files(dest: pathlib.Path) -> None:
    """Copy the repository's tracked files (what a clone holds) to ``dest``."""
    try:
        files = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, capture_output=True,
                               check=True).stdout.decode().split("\0")
    except (OSError, subprocess.CalledProcessError):
        shutil.copytree(ROOT, dest, ignore=shutil.ignore_patterns(
            ".git", ".venv", ".fmu-cache", "out", "build", "*.egg-info", "__pycache__"))
        return
    for f in filter(None, files):
        src = ROOT / f
        if src.is_file():
            (dest / f).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dest / f)


class Tutorial:
    """The tutorial folder, the virtual environment, and the blocks run so far."""

    def __init__(self, tmp: pathlib.Path) -> None:
        self.tmp = tmp
        self.venv = tmp / "venv"
        self.work = tmp / "work"
        self.work.mkdir()
        self.blocks = blocks()
        self.done = 0
        self.port = _free_port()
        self.background: list[subprocess.Popen] = []
        self.stderr: dict[int, str] = {}  # block number -> what it wrote on stderr
        path = f"{self.venv / 'bin'}{os.pathsep}{os.environ.get('PATH', '')}"
        self.env = {k: v for k, v in os.environ.items()
                    if k not in ("PYTHONPATH", "VIRTUAL_ENV", "PYTHONHOME")}
        self.env.update(PATH=path, MPLBACKEND="Agg", CI="true", PYTHONDONTWRITEBYTECODE="1")

    # -- set-up ------------------------------------------------------------------
    def install(self, body: str) -> None:
        assert body.strip() == "python -m pip install .", body
        subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(self.venv)],
                       check=True)
        site = next((self.venv / "lib").glob("python3*/site-packages"))
        # the dependencies (fmpy, numpy, scipy, matplotlib, dask...) of this environment
        dirs = [p for p in sys.path if p.endswith(("site-packages", "dist-packages"))]
        dirs = dirs or [sysconfig.get_paths()["purelib"]]
        (site / "_test_dependencies.pth").write_text("".join(f"{d}\n" for d in dirs))
        src = self.tmp / "clone"
        _repo_files(src)
        subprocess.run([sys.executable, "-m", "pip", "--python", str(self.venv / "bin/python"),
                        "install", "-q", "--no-deps", "--no-build-isolation", "--no-index",
                        "."], cwd=src, check=True, env=self.env, capture_output=True)
        # the console script `dask` that installing dask[distributed] would have made
        dask = self.venv / "bin" / "dask"
        dask.write_text(f"#!{self.venv / 'bin/python'}\nimport sys\nfrom dask.__main__ "
                        f"import main\nif __name__ == '__main__':\n    sys.exit(main())\n")
        dask.chmod(0o755)
        shutil.rmtree(src)
        where = subprocess.run([str(self.venv / "bin/python"), "-c",
                                "import cosim, controllers, fmus; print(cosim.__file__)"],
                               capture_output=True, text=True, cwd=self.work, env=self.env,
                               check=True).stdout.strip()
        assert where.startswith(str(self.venv)), f"cosim imported from {where}"

    # -- blocks --------------------------------------------------------------------
    def run_sh(self, body: str) -> str:
        out = []
        for line in body.splitlines():
            line = line.split(" #")[0].strip()
            if not line or line.startswith("#"):
                continue
            line = line.replace("8786", str(self.port))
            if line.endswith("&"):
                log = open(self.tmp / f"background_{len(self.background)}.log", "w")
                self.background.append(subprocess.Popen(
                    ["bash", "-c", line[:-1]], cwd=self.work, env=self.env,
                    stdout=log, stderr=subprocess.STDOUT, start_new_session=True))
                continue
            res = subprocess.run(["bash", "-c", line], cwd=self.work, env=self.env,
                                 capture_output=True, text=True, timeout=300)
            assert res.returncode == 0, f"{line}\n{res.stdout}\n{res.stderr}"
            out.append(res.stdout)
            self.stderr[self.done - 1] = self.stderr.get(self.done - 1, "") + res.stderr
        return "".join(out)

    def run_python(self, body: str, n: int) -> str:
        script = self.work / f"_tutorial_block_{n}.py"
        script.write_text(body)
        res = subprocess.run([str(self.venv / "bin/python"), script.name], cwd=self.work,
                             env=self.env, capture_output=True, text=True, timeout=600)
        script.unlink()
        assert res.returncode == 0, f"{body}\n{res.stdout}\n{res.stderr}"
        self.stderr[n] = self.stderr.get(n, "") + res.stderr
        return res.stdout

    def write_file(self, name: str, body: str) -> None:
        target = self.work / name
        if target.exists():  # the scenario as generated, edited as the page says
            diff = [d for d in difflib.ndiff(target.read_text().splitlines(),
                                             body.splitlines()) if d[:2] in ("- ", "+ ")]
            assert diff == ["- stop = 10.0  # the FMU's default experiment",
                            "+ stop = 5.0  # the FMU's default experiment",
                            "- # k = 4.0  # [N/m] Spring stiffness",
                            "+ k = 0.0  # [N/m] Spring stiffness"], diff
        target.write_text(body)

    def run_until(self, last_section: int) -> None:
        while self.done < len(self.blocks) and self.blocks[self.done]["section"] <= last_section:
            b = self.blocks[self.done]
            n, self.done = self.done, self.done + 1
            file = re.match(r"file=(\S+)", b["opts"])
            if file:
                self.write_file(file.group(1), b["body"])
                continue
            if b["lang"] == "sh" and "pip install" in b["body"]:
                self.install(b["body"])
                continue
            if b["lang"] == "sh":
                out = self.run_sh(b["body"])
            elif b["lang"] == "python":
                out = self.run_python(b["body"], n)
            else:
                raise AssertionError(f"a {b['lang']} block without file=: {b['body']}")
            if b["expected"] is not None:
                expected = b["expected"].replace("8786", str(self.port))
                assert matches(expected, out), \
                    f"block {n} ({b['body'][:60]}...): expected\n{expected}\ngot\n{out}"

    def stop_background(self) -> None:
        for p in self.background:
            try:
                os.killpg(p.pid, signal.SIGTERM)
            except ProcessLookupError:
                pass
        for p in self.background:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)


@pytest.fixture(scope="module")
def tutorial(tmp_path_factory):
    t = Tutorial(tmp_path_factory.mktemp("tutorial"))
    assert not str(t.work).startswith(str(ROOT))
    yield t
    t.stop_background()


def test_matches_helper():
    assert matches("a ... c\n...\nz", "a b c\nx\ny\nz\n")
    assert not matches("a ... c", "a b d\n")


def _reference_max_error(T: float, delay: int, *, m=1.0, d=0.5, kp=40.0, kd=8.0, r=1.0,
                         stop=5.0, H=1e-3, last=1.0) -> float:
    """max |x - r| over the last second of the sampled loop, by exact discretisation.

    Plant m x'' = F - d x' (k = 0), F held over each sample [t_k, t_k + T), with
    F_k = kp (r - x(t_k)) - kd v(t_k) (delay 0) or F_{k-1} (one-sample delay, F = 0
    before the first), evaluated on the communication grid t_n = n H as the master
    records it: an independent reference (matrix exponentials, no ODE solver).
    """
    A = np.array([[0.0, 1.0], [0.0, -d / m]])
    B = np.array([0.0, 1.0 / m])
    M = np.zeros((3, 3))
    M[:2, :2], M[:2, 2] = A * H, B * H
    E = expm(M)
    Phi, Gam = E[:2, :2], E[:2, 2]
    m_steps = round(T / H)
    n = int(round(stop / H))
    z = np.zeros(2)
    f_prev = 0.0
    xs = np.empty(n + 1)
    F = 0.0
    for k in range(n + 1):
        xs[k] = z[0]
        if k % m_steps == 0:
            f_now = kp * (r - z[0]) - kd * z[1]
            F, f_prev = (f_now, f_now) if delay == 0 else (f_prev, f_now)
        z = Phi @ z + Gam * F
        if not np.isfinite(z).all() or np.abs(z).max() > 1e6:
            return np.inf
    t = np.arange(n + 1) * H
    return float(np.max(np.abs(xs[t >= stop - last - 1e-9] - r)))


@pytest.mark.slow  # heavy end-to-end (seconds of CPU): python -m pytest -m slow
def test_tutorial_runs_as_shown(tutorial):
    """Sections 1-7: install, plant, controller, scenario, run, sweep, critical period."""
    tutorial.run_until(7)
    work = tutorial.work
    for f in ("Plant/variables.toml", "Plant/model.c", "fmus-build/fmi3/Plant.fmu",
              "out/pd/result.csv", "out/pd/Plant.png", "pd.png", "out/pd_sweep/max_err.png"):
        assert (work / f).is_file(), f
    assert {p.name for p in (work / "out/pd").iterdir()} == {
        "result.csv", "result.json", "Plant.png", "report.html"}  # as section 5 says
    import csv

    with open(work / "out/pd_sweep/critical.csv") as fh:
        crit = {int(r["line"][-1]): r for r in csv.DictReader(fh)}
    for delay, row in crit.items():
        lo, hi = float(row["lower"]), float(row["upper"])
        # the reference agrees with the bracket: lo meets 1 cm, hi does not
        assert _reference_max_error(lo, delay) < 0.01 <= _reference_max_error(hi, delay), row


@pytest.mark.slow
def test_tutorial_dask_section(tutorial):
    """Section 8: the same study on a Dask cluster (CLI scheduler + workers, LocalCluster)."""
    tutorial.run_until(7)
    tutorial.run_until(8)
    work = tutorial.work
    local = (work / "out/pd_sweep/summary.csv").read_text()
    assert (work / "out/pd_sweep_dask/summary.csv").read_text() == local
    assert (work / "out/pd_sweep_local/summary.csv").read_text() == local
    # the section stops what it starts: the scheduler and the workers have exited (the
    # timeout only catches a hang) ...
    for p in tutorial.background:
        assert p.wait(timeout=120) == 0, p.args
    # ... so no cluster of the page finds its port taken, also when the LocalCluster
    # block runs a second time in the same folder
    n = max(i for i, b in enumerate(tutorial.blocks) if "LocalCluster" in b["body"])
    block = tutorial.blocks[n]
    assert matches(block["expected"], tutorial.run_python(block["body"], n))
    assert "already in use" not in "".join(tutorial.stderr.values()), tutorial.stderr


def test_the_dask_section_stops_the_cluster_it_starts():
    """Section 8 as written (cheap; the slow test above runs it): the scheduler and the
    workers started in the background are shut down by the block's last line, through
    the scheduler they were started on; the LocalCluster is closed by its `with`."""
    section = [b for b in blocks() if b["section"] == 8]
    sh = next(b["body"] for b in section if b["lang"] == "sh")
    started = [line for line in sh.splitlines() if line.rstrip().endswith("&")]
    assert [line.split()[:2] for line in started] == [["dask", "scheduler"], ["dask", "worker"]]
    address = re.search(r"--port (\d+)", started[0]).group(1)
    last = sh.strip().splitlines()[-1]
    assert last == (f'python -c "from dask.distributed import Client; '
                    f"Client('tcp://127.0.0.1:{address}').shutdown()\"")
    code = next(b["body"] for b in section if b["lang"] == "python")
    assert "with LocalCluster(" in code and "as cluster, Client(cluster) as client:" in code
