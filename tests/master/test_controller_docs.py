"""The controller examples of docs/master.md ("Writing a controller") run and do what
the page says: the PD's law with its defaults, the PI's state recursion."""

import pathlib
import re

import numpy as np

ROOT = pathlib.Path(__file__).parents[2]


def _examples() -> list[str]:
    text = (ROOT / "docs" / "master.md").read_text()
    return re.findall(r"```python example=controller\n(.*?)```", text, re.S)


def test_pd_example():
    ns: dict = {}
    exec(compile(_examples()[0], "docs/master.md", "exec"), ns)  # noqa: S102 - our docs
    pd = ns["PD"]("pd", sample_period=0.01)
    assert pd.direct_feedthrough == {"u": frozenset({"x2", "v2"})}
    pd.setup(0.0)
    assert pd.evaluate()[0] == -40.0 * (0.0 - 0.3)  # zero start inputs
    pd.set_inputs(np.array([0.25, 0.5]))
    assert pd.evaluate()[0] == -40.0 * (0.25 - 0.3) - 8.0 * 0.5
    assert ns["PD"].signal_info["u"] == {"symbol": "u", "unit": "N"}


def test_pi_example_state_recursion():
    ns: dict = {}
    exec(compile(_examples()[1], "docs/master.md", "exec"), ns)  # noqa: S102 - our docs
    pi = ns["PI"]("pi", sample_period=0.1, ki=3.0)
    pi.setup(0.0)
    z = 0.0
    for k, e in enumerate([1.0, 0.5, -2.0]):
        pi.set_inputs(np.array([e]))
        assert pi.evaluate()[0] == 2.0 * e + 3.0 * z
        pi.step(0.1 * k, 0.1)
        z += 0.1 * e
