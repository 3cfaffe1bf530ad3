"""Regenerate the figures of ``docs/figures/``: ``python -m cosim.gallery``.

Runs the paper's figure scenarios (``scenarios/rascon2012_fig4/5/6.toml``, each
base + variants like ``cosim run``) and the sample-rate study
(``scenarios/rascon2012_sample_rate.toml``, or the reduced
``rascon2012_sample_rate_quick.toml`` with ``--study quick``; ``--study none`` skips
it), then copies their figures into the docs folder.  The runs go to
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

#: Scenario files whose figures are in the gallery.
FIGURE_SCENARIOS = ("rascon2012_fig4.toml", "rascon2012_fig5.toml", "rascon2012_fig6.toml")

#: Sweep files of ``--study``.
STUDIES = {"full": "rascon2012_sample_rate.toml", "quick": "rascon2012_sample_rate_quick.toml"}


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


def main(argv: list[str] | None = None) -> int:
    """Run the gallery's scenarios and study and copy their figures.

    Parameters
    ----------
    argv : list of str, optional
        Command-line arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        0 when every run is ok.
    """
    from .scenario import load_scenario
    from .study.sweep import load_sweep

    args = _parser().parse_args(argv)
    written, worst = [], 0
    for name in FIGURE_SCENARIOS:
        scenario = load_scenario(ROOT / "scenarios" / name)
        out = args.work / pathlib.Path(name).stem
        results = scenario.run_all(out, progress=None)
        worst |= any(r.status != "ok" for r in results.values())
        written += _copy([out / f for f in scenario.figure_files()], args.docs)
    if args.study != "none":
        sweep = load_sweep(ROOT / "scenarios" / STUDIES[args.study])
        out = args.work / sweep.config.name
        result = sweep.run(out, workers=args.workers)
        print(result.summary_line())
        written += _copy([out / p.file for p in sweep.config.plots], args.docs)
    for path in written:
        print(f"wrote {path}")
    return int(worst)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
