"""The packages by concern (docs/architecture.md, "Packages"): the old top-level modules
are gone, the class paths users write in scenario files still load, and
``tools/relayout.py`` brings code written for the old layout to the new one, idempotently.

(relayout: skip-file -- this file quotes the old layout on purpose.)
"""

import importlib
import importlib.machinery
import importlib.util
import pathlib
import sys

import pytest

from cosim.code.references import MOVED_MODULES, resolve
from cosim.components.component import Component
from repo_files import load_script

ROOT = pathlib.Path(__file__).resolve().parents[2]


def _relayout():
    """tools/relayout.py as a module (it is a script, not part of the package)."""
    if "relayout_tool" not in sys.modules:
        load_script(ROOT / "tools" / "relayout.py", "relayout_tool")
    return sys.modules["relayout_tool"]


def test_every_move_is_done_and_no_old_module_is_left():
    tool = _relayout()
    for old, new in tool.MOVES.items():
        assert tool.module_path(new).is_file(), new
        old_file = ROOT / (old.replace(".", "/") + ".py")
        assert not old_file.exists(), f"{old_file} is still there"
    # no compatibility modules: cosim's folder has no module of an old name (looked up in
    # the package's own path: an editable install's finder may know another checkout)
    import cosim

    for old in ("cosim.fmu_component", "cosim.recording", "cosim.cli_run", "cosim.sources"):
        assert importlib.machinery.PathFinder.find_spec(old, cosim.__path__) is None, old


@pytest.mark.parametrize("old", sorted(MOVED_MODULES))
def test_a_scenario_naming_a_class_by_its_old_module_still_loads(old):
    new = importlib.import_module(MOVED_MODULES[old])
    components = [name for name, obj in vars(new).items()
                  if isinstance(obj, type) and issubclass(obj, Component)
                  and obj.__module__ == new.__name__]
    assert components, f"{new.__name__} defines no component class"
    for name in components:
        ref = resolve(f"{old}:{name}", None, "components.x.class", base=Component)
        assert ref.obj is getattr(new, name)


def test_the_alias_table_matches_the_relayout_map():
    tool = _relayout()
    for old, new in MOVED_MODULES.items():
        assert tool.MOVES[old] == new


def test_the_tree_is_already_relaid_out():
    """Running the script again changes nothing (what the integrator runs on merges)."""
    tool = _relayout()
    stale = []
    for path in tool.text_files(ROOT):
        src = path.read_text(encoding="utf-8", errors="replace")
        if tool.rewrite_source(src, path) != src:
            stale.append(str(path.relative_to(ROOT)))
    assert stale == []


OLD_MODULE = '''\
"""Written against the old layout (cosim.recording, :mod:`cosim.fmu_component`)."""
from unittest import mock

import cosim.watchdog
from cosim import breadcrumbs, results, sources
from cosim.results import RunResult, read_csv

from ..errors import ConfigError
from ..fmu_component import FMUComponent
from .. import supervisor, watchdog
from .plan import build_plan


def f():
    from ..results import RunResult as R
    with mock.patch("cosim.streaming.MAX_CHUNK_ROWS", 3):
        return "python -m cosim.gallery", "cosim.mock:MockComponent", "cosim/trust.py", R
'''

NEW_MODULE = '''\
"""Written against the old layout (cosim.results.recording, :mod:`cosim.fmi.fmu_component`)."""
from unittest import mock

import cosim.runtime.watchdog
from cosim.components import sources
from cosim.process import breadcrumbs
from cosim.results import run_result as results
from cosim.results.run_result import RunResult, read_csv

from ..errors import ConfigError
from cosim.fmi.fmu_component import FMUComponent
from cosim.runtime import supervisor, watchdog
from .plan import build_plan


def f():
    from cosim.results.run_result import RunResult as R
    with mock.patch("cosim.results.streaming.MAX_CHUNK_ROWS", 3):
        return "python -m cosim.cli.gallery", "cosim.components.mock:MockComponent", \
"cosim/code/trust.py", R
'''.replace('\\\n"cosim/code', '"cosim/code')


def test_old_layout_code_is_rewritten_and_a_second_run_changes_nothing():
    tool = _relayout()
    here = ROOT / "cosim" / "master" / "written_for_the_old_layout.py"  # not created
    once = tool.rewrite_text(tool.rewrite_imports(OLD_MODULE, here))
    # the one import block split in two by the rewrite is re-sorted by ruff in the script
    assert sorted(once.splitlines()) == sorted(NEW_MODULE.splitlines())
    twice = tool.rewrite_text(tool.rewrite_imports(once, here))
    assert twice == once


def test_a_moved_module_reads_its_relative_imports_in_the_old_layout():
    tool = _relayout()
    src = ("from .errors import UserError\nfrom .scenario import load_scenario\n"
           "from .trust import entry_point\n")
    # cosim/cli_run.py is now cosim/cli/run.py: .scenario was cosim.scenario (not
    # cosim.cli.scenario), .trust was cosim.trust (now cosim.code.trust)
    out = tool.rewrite_imports(src, ROOT / "cosim" / "cli" / "run.py")
    assert out == ("from cosim.errors import UserError\nfrom cosim.scenario import load_scenario\n"
                   "from cosim.code.trust import entry_point\n")
    assert tool.rewrite_imports(out, ROOT / "cosim" / "cli" / "run.py") == out
    # a relative import written for the new layout, in a moved module, is left alone
    new = "from .fmu_description import load_fmu_info\nfrom .versions import versions\n"
    assert tool.rewrite_imports(new, ROOT / "cosim" / "fmi" / "fmu_component.py") == new
