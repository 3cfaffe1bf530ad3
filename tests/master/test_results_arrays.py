"""RunResult as arrays and figures (for scripts and notebooks): to_numpy, to_dict,
plot; the figure shows inline in IPython/Jupyter whatever the pyplot backend."""

import numpy as np
import pytest

import cosim

SCENARIO = {
    "connections": ["src.y -> m.u"],
    "simulation": {"stop": 0.1, "step": 0.01},
    "components": {"src": {"source": "ramp", "slope": 2.0},
                   "m": {"class": "cosim.components.mock:MockComponent", "parameters": {"a": 3.0}}},
}


@pytest.fixture(scope="module")
def result():
    return cosim.Scenario.from_dict(SCENARIO).run()


def test_to_numpy_and_to_dict(result):
    arr = result.to_numpy()
    assert arr.shape == (11, len(result.names)) and arr.dtype == float
    np.testing.assert_array_equal(arr[:, 0], result.time)
    two = result.to_numpy("time", "m.y")
    np.testing.assert_array_equal(two[:, 1], 3.0 * 2.0 * result.time)  # y = a u, u = 2 t
    d = result.to_dict()
    assert list(d) == list(result.names)
    d["m.y"][0] = 99.0  # a copy
    assert result["m.y"][0] == 0.0
    with pytest.raises(KeyError, match="no column 'nope'"):
        result.to_numpy("nope")


def test_plot_returns_a_figure_that_displays_inline(result):
    from matplotlib.figure import Figure

    fig = result.plot("m.y", "src.y", title="ramp")
    assert isinstance(fig, Figure) and len(fig.axes) == 2
    np.testing.assert_array_equal(fig.axes[0].lines[0].get_ydata(), result["m.y"])
    png = fig._repr_png_()
    assert png[:8] == b"\x89PNG\r\n\x1a\n"
    assert len(result.plot().axes) == len(result.names) - 1
    from IPython.core.interactiveshell import InteractiveShell  # the test extra has ipython

    data, _ = InteractiveShell.instance().display_formatter.format(fig)
    assert data["image/png"][:8] == b"\x89PNG\r\n\x1a\n"
