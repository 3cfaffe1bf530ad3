"""A Python component's exception names the user's file and line in its one line; the
traceback follows with ``-v``."""

import pytest

import cosim
from cosim.cli import configure_logging, main
from cosim.errors import ComponentRaised

CONTROLLER = '''\
import cosim


def gain(x):
    return 1 / x


@cosim.sampled_controller(inputs=["e"], outputs=["u"])
def Inverse(t, y, p):
    return gain(y.e)
'''

SCENARIO = '''
connections = ["src.y -> ctrl.e"]
[simulation]
stop = 0.05
step = 0.01
[components.src]
source = "ramp"
start_time = 0.02
[components.ctrl]
class = "mypd:Inverse"
'''


@pytest.fixture(autouse=True)
def _quiet_logging_after():
    yield
    configure_logging(0)


@pytest.fixture
def scenario(tmp_path):
    (tmp_path / "mypd.py").write_text(CONTROLLER)
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO)
    return path


def test_the_python_api_error_names_the_line(scenario):
    with pytest.raises(ComponentRaised) as info:
        cosim.load_scenario(scenario, {"simulation.on_failure": "error"}).run()
    assert info.value.location == "mypd.py:5: return 1 / x"
    assert str(info.value) == ("ctrl: evaluate raised ZeroDivisionError at t = 0 "
                               "(mypd.py:5: return 1 / x): float division by zero")


def test_cosim_run_prints_file_and_line_and_the_traceback_with_v(scenario, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["run", str(scenario), "--out", str(out), "--trust", "--no-plots",
                 "--no-report"]) == 1
    captured = capsys.readouterr()
    text = captured.out + captured.err
    assert "ctrl: evaluate raised ZeroDivisionError at t = 0 (mypd.py:5: return 1 / x): " \
           "float division by zero" in text
    assert "Traceback" not in text
    assert main(["run", str(scenario), "--out", str(out), "--trust", "--no-plots",
                 "--no-report", "-v"]) == 1
    err = capsys.readouterr().err
    assert "INFO cosim.master.loop: ctrl: evaluate raised ZeroDivisionError" in err
    assert "Traceback (most recent call last):" in err
    assert f'File "{tmp_path / "mypd.py"}", line 10, in Inverse' in err
    assert f'File "{tmp_path / "mypd.py"}", line 5, in gain' in err


def test_no_location_when_cosim_itself_raised(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('[simulation]\nstop = 0.01\nstep = 0.001\n[components.src]\n'
                    'source = "expression"\nexpression = "1/(t - 0.005)"\n')
    with pytest.raises(ComponentRaised) as info:
        cosim.load_scenario(path).run()
    assert info.value.location == ""
    assert str(info.value) == ("src: evaluate raised ZeroDivisionError at t = 0.005: "
                               "float division by zero")


def test_docs_show_the_line():
    import pathlib
    doc = " ".join((pathlib.Path(__file__).parents[2] / "docs" / "master.md").read_text()
                   .split())
    assert ("`ctrl: evaluate raised ZeroDivisionError at t = 0.5 (mypd.py:12: return 1 / x): "
            "float division by zero`; `cosim -v` also prints the traceback") in doc
