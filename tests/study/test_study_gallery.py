"""python -m cosim.gallery: runs the figure scenarios and a study, copies their figures
into the docs folder (here shortened: 0.05 s runs, the small scenario sweep)."""

import pathlib

from cosim import gallery


def test_gallery_regenerates_the_docs_figures(scenario_sweep, tmp_path, monkeypatch, capsys):
    import cosim.scenario

    real = cosim.scenario.load_scenario
    monkeypatch.setattr(cosim.scenario, "load_scenario",
                        lambda path, overrides=None: real(path, {"simulation.stop": 0.05}))
    monkeypatch.setitem(gallery.STUDIES, "full", (str(scenario_sweep(bad=False)),))
    docs = tmp_path / "docs"
    assert gallery.main(["--docs", str(docs), "--work", str(tmp_path / "work"),
                         "--workers", "1"]) == 0
    names = sorted(p.name for p in docs.iterdir())
    assert names == sorted([
        "max_e_last5.png", "rascon2012_fig4.png", "rascon2012_fig5.png",
        "rascon2012_fig6.png", "lian1998_causal.png"] + [
        f"lian1998_fig2_4{part}_{run}.png" for part in ("", "_errors")
        for run in ("base", "boundary_layer", "linear")])
    figures = pathlib.Path(gallery.ROOT) / "docs" / "figures"   # every run figure of the docs
    assert set(names) - {"max_e_last5.png"} == {
        p.name for p in figures.iterdir() if "study" not in p.name}
    for name in names:
        assert (docs / name).read_bytes()[:4] == b"\x89PNG"
    assert (docs / "rascon2012_fig5.png").read_bytes() == \
        (tmp_path / "work" / "rascon2012_fig5" / "rascon2012_fig5.png").read_bytes()
    out = capsys.readouterr().out
    assert f"wrote {docs / 'rascon2012_fig5.png'}" in out
