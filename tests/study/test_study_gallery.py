"""python -m cosim.cli.gallery regenerates exactly the figures the docs embed.

- The gallery's entries write the figures that README.md and docs/*.md embed
  (``![...](figures/NAME)``), and docs/figures holds exactly those (no stale image).
- A shortened gallery (0.05 s runs; the studies on two sample periods, 7 s runs)
  writes every figure into the docs folder, removes a stale image there, and each figure
  has the axis labels and units the docs state (read from the matplotlib objects as they
  are saved).  The expected labels are written here from the documented units
  (docs/rascon2012.md "Units in figures", docs/lian1998.md "Outputs", docs/study.md),
  not from the code that produces them.
- Slow: the whole gallery into a temporary folder produces every embedded figure, with
  the same labels.
"""

import pathlib
import re

import pytest
from matplotlib.figure import Figure

from cosim.cli import gallery

ROOT = pathlib.Path(gallery.ROOT)
DOCS_FIGURES = ROOT / "docs" / "figures"

RASCON_PANELS = ["q6 [m]", "q7 [m/s]", "s [m]", "u [N]"]
LIAN_PANELS = ["q2d, q2 [m]", "q2d', q2' [m/s]", "lambda_d, lambda [N/m]"]
LIAN_ERRORS = ["e_q2 [m]", "e_lambda [N/m]", "s1, s2 [m/s]"]
TIME = "time t [s]"
H = "h [s]"

#: figure -> (x label, y labels of the panels, top to bottom)
LABELS = {
    "rascon2012_fig4.png": (TIME, RASCON_PANELS),
    "rascon2012_fig5.png": (TIME, RASCON_PANELS),
    "rascon2012_fig6.png": (TIME, RASCON_PANELS + ["w1, w2 [N]"]),   # + the disturbances
    **{f"lian1998_fig2_4_{run}.png": (TIME, LIAN_PANELS)
       for run in ("base", "boundary_layer", "linear")},
    **{f"lian1998_fig2_4_errors_{run}.png": (TIME, LIAN_ERRORS)
       for run in ("base", "boundary_layer", "linear")},
    "lian1998_causal.png": (TIME, ["lambda [N/m]", "tau1 [N]"]),
    "study_iae_undisturbed.png": (H, ["IAE of q6 [m s]"]),
    "study_iae_disturbed.png": (H, ["IAE of q6 [m s]"]),
    "study_max_q6_undisturbed.png": (H, ["max |q6|, last 5 s [m]"]),
    "study_max_q6_disturbed.png": (H, ["max |q6|, last 5 s [m]"]),
    "study_max_q6_exact_contact.png": (H, ["max |q6|, last 5 s [m]"]),
    "study_tv_u_undisturbed.png": (H, ["total variation rate of u [N/s]"]),
    "study_tv_u_disturbed.png": (H, ["total variation rate of u [N/s]"]),
    "lian1998_study_max_e_q2.png": (H, ["max |e_q2|, last 6.28 s [m]"]),
    "lian1998_study_rms_e_lambda.png": (H, ["RMS of e_lambda, last 6.28 s [N/m]"]),
    "lian1998_study_rms_e_q2.png": (H, ["RMS of e_q2 [m]"]),
    "robustness_two_loops.png": (TIME, ["q6 (SMC) [m]", "q6 (SMC + H-inf) [m]",
                                        "u (SMC) [N]", "u (SMC + H-inf) [N]"]),
    "robustness_jitter_max_q6_undisturbed.png": (H, ["max |q6|, last 5 s [m]"]),
    "robustness_jitter_iae_disturbed.png": (H, ["IAE of q6 [m s]"]),
    "robustness_dropouts_max_q6_undisturbed.png": (H, ["max |q6|, last 5 s [m]"]),
    "robustness_dropouts_iae_disturbed.png": (H, ["IAE of q6 [m s]"]),
    "robustness_cpu_max_q6_smc.png": (H, ["SMC loop: max |q6|, last 5 s [m]"]),
    "robustness_cpu_max_q6_hinf.png": (H, ["SMC + H-inf loop: max |q6|, last 5 s [m]"]),
}


def embedded_figures() -> set[str]:
    """Figures the README and the docs show (``![...](figures/NAME)``)."""
    names = set()
    for md in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        names |= set(re.findall(r"!\[[^\]]*\]\((?:docs/)?figures/([^)\s]+)\)", md.read_text()))
    return names


def gallery_figures(entries=None) -> list[str]:
    return [f for e in (entries or gallery.GALLERY) for f in e.figures()]


def test_the_gallery_writes_what_the_docs_embed_and_the_folder_holds_nothing_else():
    written = gallery_figures()
    assert len(written) == len(set(written))              # no two entries write one file
    assert set(written) == embedded_figures() == set(LABELS)
    in_folder = {p.name for p in DOCS_FIGURES.iterdir() if p.suffix in gallery.IMAGE_SUFFIXES}
    assert in_folder == set(written)


def test_list_names_every_entry_and_its_figures(capsys):
    assert gallery.main(["--list"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [ln.split(" ")[0] for ln in lines] == [e.name for e in gallery.GALLERY]
    assert lines[0] == "rascon2012_fig4 (overlay): rascon2012_fig4.png"


@pytest.fixture
def drawn(monkeypatch):
    """Figures by file name as they are saved (then saved for real)."""
    figures = {}
    real = Figure.savefig

    def savefig(self, path, **kw):
        figures[pathlib.Path(path).name] = self
        return real(self, path, **kw)

    monkeypatch.setattr(Figure, "savefig", savefig)
    return figures


def check_labels(names, figures):
    for name in names:
        fig = figures[name]
        xlabel, ylabels = LABELS[name]
        assert [ax.get_ylabel() for ax in fig.axes] == ylabels, name
        assert fig.axes[-1].get_xlabel() == xlabel, name
        title = fig._suptitle.get_text() if fig._suptitle is not None else fig.axes[0].get_title()
        assert title, name
        for ax in fig.axes:
            lines = [ln for ln in ax.lines if not ln.get_label().startswith("_")]
            looks = [(ln.get_color(), str(ln.get_linestyle()), ln.get_marker()) for ln in lines]
            assert looks and len(set(looks)) == len(looks), name  # every line its own look
            if xlabel == TIME:  # run figures (one signal per run and panel, or one run):
                # every line its colour and its line style, readable in grey
                assert len({ln.get_color() for ln in lines}) == len(lines), name
                assert len({str(ln.get_linestyle()) for ln in lines}) == len(lines), name


def shortened_study(name: str, folder: pathlib.Path) -> gallery.GalleryEntry:
    """The study ``name`` on two sample periods (0.02, 0.1 s) and 7 s runs (the metrics'
    last 5 s and last 2 pi s fit), its bisection on h = 7/N."""
    text = (ROOT / "scenarios" / f"{name}.toml").read_text()
    base = re.search(r'^base = "([^"]+)"', text, re.M).group(1)
    text = text.replace(f'base = "{base}"', f'base = "{(ROOT / "scenarios" / base).as_posix()}"')
    text, n_axis = re.subn(r"^log = \{[^}]*\}", "values = [0.02, 0.1]", text, count=1,
                           flags=re.M)
    text = re.sub(r"divisor_of = [0-9.e+-]+", "divisor_of = 7.0", text)
    text = text.replace("[set]\n", '[set]\n"simulation.stop" = 7.0\n', 1)
    assert n_axis == 1 and '"simulation.stop" = 7.0' in text
    folder.mkdir(exist_ok=True)
    (folder / f"{name}.toml").write_text(text)
    return gallery.GalleryEntry(name, "study", folder)


@pytest.mark.slow  # heavy end-to-end (seconds of CPU): python -m pytest -m slow
def test_shortened_gallery_writes_every_figure_with_its_labels(drawn, tmp_path, monkeypatch,
                                                                capsys):
    import cosim.scenario

    real = cosim.scenario.load_scenario
    monkeypatch.setattr(cosim.scenario, "load_scenario",
                        lambda path, overrides=None: real(path, {"simulation.stop": 0.05}))
    entries = tuple(shortened_study(e.name, tmp_path / "scenarios") if e.kind == "study" else e
                    for e in gallery.GALLERY)
    monkeypatch.setattr(gallery, "GALLERY", entries)
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "stale.png").write_bytes(b"\x89PNG")
    (docs / "README.md").write_text("kept")
    assert gallery.main(["--docs", str(docs), "--work", str(tmp_path / "work"),
                         "--workers", "1"]) == 0
    names = {p.name for p in docs.iterdir()}
    assert names == set(LABELS) | {"README.md"}
    for name in LABELS:
        assert (docs / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (docs / "rascon2012_fig5.png").read_bytes() == \
        (tmp_path / "work" / "rascon2012_fig5" / "rascon2012_fig5.png").read_bytes()
    check_labels(LABELS, drawn)
    out = capsys.readouterr().out
    assert f"wrote {docs / 'rascon2012_fig5.png'}" in out
    assert f"removed {docs / 'stale.png'} (no gallery entry writes it)" in out
    assert re.search(rf"^gallery: {len(LABELS)} figures in \d+ s$", out, re.M)


def test_only_runs_one_entry_and_removes_nothing(tmp_path, monkeypatch, capsys):
    import cosim.scenario

    real = cosim.scenario.load_scenario
    monkeypatch.setattr(cosim.scenario, "load_scenario",
                        lambda path, overrides=None: real(path, {"simulation.stop": 0.05}))
    docs = tmp_path / "docs"
    docs.mkdir()
    (docs / "other.png").write_bytes(b"\x89PNG")
    assert gallery.main(["--only", "rascon2012_fig4", "--docs", str(docs),
                         "--work", str(tmp_path / "work")]) == 0
    assert sorted(p.name for p in docs.iterdir()) == ["other.png", "rascon2012_fig4.png"]


def test_an_unknown_entry_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exc:
        gallery.main(["--only", "fig5"])
    assert exc.value.code == 2
    assert "argument --only: invalid choice: 'fig5'" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.timeout(7200)
def test_whole_gallery_produces_every_embedded_figure(drawn, tmp_path, capsys):
    docs = tmp_path / "docs"
    assert gallery.main(["--docs", str(docs), "--work", str(tmp_path / "work")]) == 0
    embedded = embedded_figures()
    assert {p.name for p in docs.iterdir()} == embedded
    for name in embedded:
        assert (docs / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    check_labels(embedded, drawn)


def test_gallery_takes_sigint_even_when_it_was_ignored_at_start():
    """A gallery started as ``cmd &`` (SIGINT ignored) still stops on Ctrl-C."""
    import signal

    from cosim.cli import gallery

    before = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        assert gallery.main(["--list"]) == 0
        assert signal.getsignal(signal.SIGINT) is signal.default_int_handler
        with pytest.raises(KeyboardInterrupt):
            signal.raise_signal(signal.SIGINT)
    finally:
        signal.signal(signal.SIGINT, before)
