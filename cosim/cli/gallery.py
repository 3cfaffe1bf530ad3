"""Regenerate every figure of ``docs/figures/``: ``python -m cosim.cli.gallery``.

The gallery is :data:`GALLERY`: the papers' figure scenarios, run like ``cosim run``
(base + variants: ``rascon2012_fig4/5/6`` and ``lian1998_causal`` with the runs
overlaid; ``lian1998_fig2_4`` one figure per run, ``<file>_<run>.png``, as
``docs/lian1998.md`` shows them; ``robustness_rascon_two_loops``, two loops on one
CPU), the two full sample-rate studies (``rascon2012_sample_rate``,
``lian1998_sample_rate``) and the robustness studies of ``docs/robustness.md``
(``robustness_rascon_jitter``, ``robustness_rascon_dropouts``, ``robustness_rascon_cpu``).  Each entry's figures are
copied into the docs folder; a whole run also removes the images there that no entry
writes, so the folder holds exactly the figures the docs show.  The runs go to
``out/gallery/`` (``--work``): a study run there before is resumed, so only the points
whose code changed are recomputed.

Options: ``--only NAME`` (repeatable: one entry, e.g. ``--only rascon2012_fig5``),
``--list`` (the entries and their figures, nothing run), ``--docs DIR`` (default
``docs/figures``), ``--work DIR``, ``--workers N`` (of the studies).
"""

from __future__ import annotations

import argparse
import pathlib
import shutil
import signal
import sys
import time
from dataclasses import dataclass

from cosim.atomic import atomic_path

__all__ = ["main", "GalleryEntry", "GALLERY", "IMAGE_SUFFIXES"]

ROOT = pathlib.Path(__file__).resolve().parents[2]

#: Files of the docs folder that are figures (a whole run removes those not in the gallery).
IMAGE_SUFFIXES = (".png", ".pdf", ".svg")


@dataclass(frozen=True)
class GalleryEntry:
    """One scenario or sweep of the gallery.

    Attributes
    ----------
    name : str
        Its name for ``--only`` (the file's stem).
    kind : {"overlay", "single", "study"}
        ``overlay``: the figures of ``cosim run`` (every run overlaid); ``single``: one
        figure per run, named and titled for it; ``study``: a sweep's plots.
    directory : pathlib.Path
        Folder of the file (``scenarios/``).
    """

    name: str
    kind: str
    directory: pathlib.Path = ROOT / "scenarios"

    @property
    def path(self) -> pathlib.Path:
        """The scenario or sweep file."""
        return self.directory / f"{self.name}.toml"

    def figures(self) -> list[str]:
        """File names of the figures this entry writes into the docs folder.

        Returns
        -------
        list of str
        """
        if self.kind == "study":
            from cosim.study.config import read_sweep_config

            return [p.file for p in read_sweep_config(self.path).plots]
        from cosim.scenario import load_scenario

        scenario = load_scenario(self.path)
        if self.kind == "overlay":
            return scenario.figure_files()
        return [f for run in ("base",) + scenario.variants for f in scenario.figure_files(run)]

    def run(self, work: pathlib.Path, workers: int | None = None) -> list[pathlib.Path]:
        """Run the entry into ``work/<name>``; return the figures written there.

        Parameters
        ----------
        work : pathlib.Path
            Folder of the gallery's runs.
        workers : int, optional
            Worker processes of a study.

        Returns
        -------
        list of pathlib.Path
        """
        out = work / self.name
        if self.kind == "study":
            from cosim.study.sweep import load_sweep

            sweep = load_sweep(self.path)
            result = sweep.run(out, workers=workers)
            print(f"{self.name}: {result.summary_line()}")
            return [out / p.file for p in sweep.config.plots]
        from cosim.results.plotting import plot_scenario
        from cosim.scenario import load_scenario

        scenario = load_scenario(self.path)
        results = scenario.run_all(out, progress=None)
        if self.kind == "overlay":
            return [out / f for f in scenario.figure_files()]
        files = []
        for name, run_result in results.items():
            run = scenario if name == "base" else scenario.with_variant(name)
            files += plot_scenario(scenario.spec.plots, {run.label: run_result}, out,
                                   title=scenario.title, suffix=f"_{name}",
                                   title_suffix=f" [{run.label} only]")
        return files


#: The gallery, in the order it runs (the studies last: they take longest).
GALLERY = (GalleryEntry("rascon2012_fig4", "overlay"),
           GalleryEntry("rascon2012_fig5", "overlay"),
           GalleryEntry("rascon2012_fig6", "overlay"),
           GalleryEntry("lian1998_fig2_4", "single"),
           GalleryEntry("lian1998_causal", "overlay"),
           GalleryEntry("robustness_rascon_two_loops", "overlay"),
           GalleryEntry("rascon2012_sample_rate", "study"),
           GalleryEntry("lian1998_sample_rate", "study"),
           GalleryEntry("robustness_rascon_jitter", "study"),
           GalleryEntry("robustness_rascon_dropouts", "study"),
           GalleryEntry("robustness_rascon_cpu", "study"))


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m cosim.cli.gallery",
                                description="Regenerate the figures of docs/figures/.")
    p.add_argument("--only", action="append", metavar="NAME",
                   choices=[e.name for e in GALLERY],
                   help="run only this entry (repeatable; see --list)")
    p.add_argument("--list", action="store_true",
                   help="list the entries and their figures, run nothing")
    p.add_argument("--docs", type=pathlib.Path, default=ROOT / "docs" / "figures",
                   help="folder of the gallery (default: docs/figures)")
    p.add_argument("--work", type=pathlib.Path, default=pathlib.Path("out") / "gallery",
                   help="folder of the runs (default: out/gallery)")
    p.add_argument("--workers", type=int, default=None, help="worker processes of the studies")
    return p


def _copy(files, docs: pathlib.Path) -> list[pathlib.Path]:
    docs.mkdir(parents=True, exist_ok=True)
    out = []
    for f in files:
        with atomic_path(docs / f.name) as tmp:  # a symlink there is replaced
            shutil.copyfile(f, tmp)
        out.append(docs / f.name)
    return out


def _remove_stale(docs: pathlib.Path, keep: set[str]) -> list[pathlib.Path]:
    stale = [p for p in sorted(docs.iterdir())
             if p.suffix in IMAGE_SUFFIXES and p.name not in keep]
    for p in stale:
        p.unlink()
    return stale


def accept_interrupts() -> None:
    """Let Ctrl-C (SIGINT) stop the gallery whatever disposition it inherited.

    A command started in the background of a script (``cmd &``) inherits SIGINT
    ignored; Python then never raises :class:`KeyboardInterrupt`, and a gallery run of
    several minutes could only be stopped by SIGTERM.  The ``cosim`` commands install
    their own handlers (:mod:`cosim.runtime.watchdog`); this entry point restores Python's
    default one, so that the studies it runs stop and keep their stored points.
    """
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


def main(argv: list[str] | None = None) -> int:
    """Run the gallery's scenarios and studies and copy their figures.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0 (runs that diverge by design, as ``lian1998_causal``, are figures too).
    """
    args = _parser().parse_args(argv)
    accept_interrupts()
    entries = [e for e in GALLERY if not args.only or e.name in args.only]
    if args.list:
        for entry in entries:
            print(f"{entry.name} ({entry.kind}): {', '.join(entry.figures())}")
        return 0
    start = time.perf_counter()
    written = []
    for entry in entries:
        written += _copy(entry.run(args.work, args.workers), args.docs)
    for path in written:
        print(f"wrote {path}")
    if not args.only:
        for path in _remove_stale(args.docs, {p.name for p in written}):
            print(f"removed {path} (no gallery entry writes it)")
    print(f"gallery: {len(written)} figures in {time.perf_counter() - start:.0f} s")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
