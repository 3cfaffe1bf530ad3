"""Regenerate the figures of ``docs/figures/``: ``python -m cosim.gallery``.

Runs the papers' figure scenarios like ``cosim run`` (base + variants:
``scenarios/rascon2012_fig4/5/6.toml`` and ``lian1998_causal.toml`` with the runs
overlaid; ``lian1998_fig2_4.toml`` one figure per run, ``<file>_<run>.png``, as
``docs/lian1998.md`` shows them) and the sample-rate studies
(``scenarios/rascon2012_sample_rate.toml`` and ``lian1998_sample_rate.toml``, or the
reduced ``*_quick.toml`` with ``--study quick``; ``--study none`` skips them), then
copies their figures into the docs folder.  The runs go to
``out/gallery/`` (``--work``): a study run there before is resumed, so only the
points whose code changed are recomputed.

Options: ``--docs DIR`` (default ``docs/figures``), ``--work DIR``, ``--study
{full,quick,none}``, ``--workers N``.
"""

from __future__ import annotations

import argparse
import pathlib
import shutil
import sys

__all__ = ["main", "FIGURE_SCENARIOS", "STUDIES"]

ROOT = pathlib.Path(__file__).resolve().parents[1]

#: Scenario files whose figures are in the gallery: ``"overlay"`` (the figures of
#: ``cosim run``) or ``"single"`` (one figure per run, named and titled for it).
FIGURE_SCENARIOS = {"rascon2012_fig4.toml": "overlay", "rascon2012_fig5.toml": "overlay",
                    "rascon2012_fig6.toml": "overlay", "lian1998_fig2_4.toml": "single",
                    "lian1998_causal.toml": "overlay"}

#: Sweep files of ``--study``.
STUDIES = {"full": ("rascon2012_sample_rate.toml", "lian1998_sample_rate.toml"),
           "quick": ("rascon2012_sample_rate_quick.toml", "lian1998_sample_rate_quick.toml")}


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m cosim.gallery",
                                description="Regenerate the figures of docs/figures/.")
    p.add_argument("--docs", type=pathlib.Path, default=ROOT / "docs" / "figures",
                   help="folder of the gallery (default: docs/figures)")
    p.add_argument("--work", type=pathlib.Path, default=pathlib.Path("out") / "gallery",
                   help="folder of the runs (default: out/gallery)")
    p.add_argument("--study", choices=("full", "quick", "none"), default="full",
                   help="which sample-rate study to run (default: full)")
    p.add_argument("--workers", type=int, default=None, help="worker processes of the study")
    return p


def _copy(files, docs: pathlib.Path) -> list[pathlib.Path]:
    docs.mkdir(parents=True, exist_ok=True)
    out = []
    for f in files:
        shutil.copyfile(f, docs / f.name)
        out.append(docs / f.name)
    return out


def _figures(scenario, out: pathlib.Path, mode: str) -> list[pathlib.Path]:
    """Run ``scenario`` (every run) into ``out``; return its gallery figures."""
    from .plotting import plot_scenario

    results = scenario.run_all(out, progress=None)
    if mode == "overlay":
        return [out / f for f in scenario.figure_files()]
    files = []
    for name, result in results.items():
        run = scenario if name == "base" else scenario.with_variant(name)
        files += plot_scenario(scenario.spec.plots, {run.label: result}, out,
                               title=scenario.title, suffix=f"_{name}",
                               title_suffix=f" [{run.label} only]")
    return files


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
    from .scenario import load_scenario
    from .study.sweep import load_sweep

    args = _parser().parse_args(argv)
    written = []
    for name, mode in FIGURE_SCENARIOS.items():
        scenario = load_scenario(ROOT / "scenarios" / name)
        written += _copy(_figures(scenario, args.work / pathlib.Path(name).stem, mode),
                         args.docs)
    for name in () if args.study == "none" else STUDIES[args.study]:
        sweep = load_sweep(ROOT / "scenarios" / name)
        out = args.work / sweep.config.name
        result = sweep.run(out, workers=args.workers)
        print(result.summary_line())
        written += _copy([out / p.file for p in sweep.config.plots], args.docs)
    for path in written:
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
