"""The declared component protocol (cosim.components.protocol, docs/architecture.md):
every component class of cosim and controllers implements it with compatible
signatures, and the master reads no private attribute of another object and no
component member the protocol does not declare."""

import ast
import functools
import importlib
import importlib.util
import inspect
import pathlib
import pkgutil
import typing

import numpy as np
import pytest

import controllers
import cosim
from cosim.components.component import Component, offers
from cosim.components.protocol import OPTIONAL, REQUIRED, ComponentProtocol, NativeInterface

ROOT = pathlib.Path(__file__).resolve().parents[2]
MASTER = ROOT / "cosim" / "master"


def _component_classes() -> list[type]:
    """Every Component subclass defined in cosim and controllers."""
    for package in (cosim, controllers):
        for info in pkgutil.walk_packages(package.__path__, package.__name__ + "."):
            if info.name.endswith("__main__"):
                continue
            importlib.import_module(info.name)
    seen: dict[str, type] = {}
    todo = [Component]
    while todo:
        cls = todo.pop()
        for sub in cls.__subclasses__():
            if sub.__module__.split(".")[0] in ("cosim", "controllers"):
                seen[f"{sub.__module__}.{sub.__qualname__}"] = sub
            todo.append(sub)
    return [seen[k] for k in sorted(seen)]


CLASSES = _component_classes()


def test_the_protocol_lists_every_member_once():
    members = set(typing.get_type_hints(ComponentProtocol)) | {
        n for n, v in vars(ComponentProtocol).items()
        if callable(v) or isinstance(v, property)} - {"__init__", "__subclasshook__"}
    members = {m for m in members if not m.startswith("_")}
    assert members == set(REQUIRED) | set(OPTIONAL)
    assert not set(REQUIRED) & set(OPTIONAL)
    # the base class gives every optional member its default
    for m in OPTIONAL:
        assert hasattr(Component, m), m


def test_there_are_component_classes_to_check():
    names = {c.__name__ for c in CLASSES}
    assert {"FMUComponent", "MEComponent", "ProcessIsolated", "MockComponent", "Step",
            "Table", "SampledController", "Controller", "SlidingModeController",
            "SMCHinfController", "MotionForceSMC"} <= names


def _positional(sig: inspect.Signature) -> list[inspect.Parameter]:
    return [p for p in sig.parameters.values()
            if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]


@pytest.mark.parametrize("cls", CLASSES, ids=lambda c: f"{c.__module__}.{c.__name__}")
def test_every_component_class_has_the_protocol_members_with_compatible_signatures(cls):
    for member in REQUIRED + OPTIONAL:
        declared = inspect.getattr_static(ComponentProtocol, member, None)
        if declared is None or isinstance(declared, property):
            # a data member: a class attribute, a property, or annotated and set in
            # __init__ (name)
            assert hasattr(cls, member) or any(member in getattr(k, "__annotations__", {})
                                               for k in cls.__mro__), (cls, member)
            continue
        impl = getattr(cls, member)
        assert callable(impl), (cls, member)
        want = _positional(inspect.signature(declared))
        have = inspect.signature(impl)
        got = _positional(have)
        # the same positional parameters (self first); any further one has a default
        assert len(got) >= len(want), (cls, member, have)
        assert all(p.default is not p.empty for p in got[len(want):]), (cls, member, have)
        assert all(p.default is not p.empty or p.kind is p.VAR_KEYWORD
                   for p in have.parameters.values() if p.kind is p.KEYWORD_ONLY), \
            (cls, member, have)


def test_instances_satisfy_the_runtime_protocol(two_mass_fmu):
    from controllers.smc import SlidingModeController
    from cosim.components.mock import MockComponent
    from cosim.components.sources import Step
    from cosim.fmi.fmu_component import FMUComponent
    from cosim.fmi.isolation import ProcessIsolated

    plant = FMUComponent("plant", str(two_mass_fmu[2]))
    isolated = ProcessIsolated(FMUComponent("plant", str(two_mass_fmu[2])))
    comps = [plant, isolated, MockComponent("m", inputs=["u"], outputs=["y"]),
             Step("s", time=0.1, final=2.0), SlidingModeController("ctrl", sample_period=1e-3)]
    try:
        for c in comps:
            assert isinstance(c, ComponentProtocol), c
        # the proxy declares what the FMU behind it declares
        assert isolated.port_types == plant.port_types
        assert isolated.signal_types == plant.signal_types
        assert isolated.handles_variable_steps == plant.handles_variable_steps
        assert not isinstance(object(), ComponentProtocol)
    finally:
        for c in comps:
            c.terminate()


def test_the_optional_members_default_to_not_offered():
    from cosim.components.mock import MockComponent
    from cosim.components.sources import Step

    m = MockComponent("m", inputs=["u"], outputs=["y"])
    assert (m.signal_types, m.port_types, m.port_arrays) == ({}, {}, {})
    assert m.handles_variable_steps is True
    assert m.port_refusal("u") is None and m.describe() == {}
    assert m.native_interface() is None and m.compiled_refusal() is None
    assert m.outputs_on_grid(np.zeros(3)) is None
    assert not offers(m, "set_time") and not offers(m, "outputs_on_grid")
    s = Step("s", time=0.1, final=2.0)
    assert offers(s, "set_time") and offers(s, "outputs_on_grid")
    with pytest.raises(ValueError, match="not an optional member"):
        offers(m, "evaluate")


def test_an_fmu_gives_the_compiled_loop_a_frozen_native_interface(two_mass_fmu):
    import ctypes
    import dataclasses

    from cosim.fmi.fmu_component import FMUComponent

    plant = FMUComponent("plant", str(two_mass_fmu[2]))
    assert plant.native_interface() is None  # not set up
    plant.setup(0.0)
    try:
        native = plant.native_interface()
        assert isinstance(native, NativeInterface) and native.fmi_version == 2
        with pytest.raises(dataclasses.FrozenInstanceError):
            native.instance = 0  # type: ignore[misc]
        # the value references at vr_in / vr_out are the FMU's, port by port
        info = plant.info
        want_in = [info.variables[info.ports[n][0]].valueReference for n in plant.input_names]
        want_out = [info.variables[info.ports[n][0]].valueReference
                    for n in plant.output_names]
        vr_in = (ctypes.c_uint32 * len(want_in)).from_address(native.vr_in)
        vr_out = (ctypes.c_uint32 * len(want_out)).from_address(native.vr_out)
        assert list(vr_in) == want_in and list(vr_out) == want_out
        assert all(a > 0 for a in (native.set_real, native.get_real, native.do_step,
                                   native.instance))
        # sync: the time and inputs the component carries on from
        u = np.arange(1.0, 1.0 + len(plant.input_names))
        native.sync(0.25, u)
        assert native.time() == 0.25
    finally:
        plant.terminate()


# ------------------------------------------------------------ the master's reads
def _master_sources() -> list[tuple[pathlib.Path, ast.Module]]:
    return [(p, ast.parse(p.read_text(), str(p))) for p in sorted(MASTER.glob("*.py"))]


def test_the_master_reads_no_private_attribute_of_another_object():
    """``obj._name`` only on ``self`` / ``cls`` (a module's own privates are names,
    not attributes); no ``getattr(obj, "_name")`` either."""
    found = []
    for path, tree in _master_sources():
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and node.attr.startswith("_") \
                    and not node.attr.startswith("__"):
                base = node.value
                if not (isinstance(base, ast.Name) and base.id in ("self", "cls")):
                    found.append(f"{path.name}:{node.lineno}: {ast.unparse(node)}")
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) \
                    and node.func.id in ("getattr", "hasattr", "setattr") \
                    and len(node.args) > 1 and isinstance(node.args[1], ast.Constant) \
                    and str(node.args[1].value).startswith("_"):
                found.append(f"{path.name}:{node.lineno}: {ast.unparse(node)}")
    assert found == []


def test_the_private_attribute_check_finds_one():
    tree = ast.parse("def f(c):\n    return c._f_step\n")
    hits = [n for n in ast.walk(tree) if isinstance(n, ast.Attribute)
            and n.attr.startswith("_") and not (isinstance(n.value, ast.Name)
                                                and n.value.id in ("self", "cls"))]
    assert [ast.unparse(h) for h in hits] == ["c._f_step"]


def test_the_master_probes_no_undeclared_component_member():
    """``getattr(c, "name", default)`` on a component names a protocol member; the
    master declares what it uses instead of probing (no default-taking getattr on a
    component)."""
    found = []
    for path, tree in _master_sources():
        for node in ast.walk(tree):
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) \
                    and node.func.id == "getattr" and len(node.args) == 3 \
                    and isinstance(node.args[0], ast.Name) \
                    and node.args[0].id in ("c", "comp", "component", "cls"):
                found.append(f"{path.name}:{node.lineno}: {ast.unparse(node)}")
    assert found == []


def _imported_cosim_modules(tree: ast.Module, module: str) -> dict[str, str]:
    """Names a file binds to cosim modules (``from cosim.fmi import fmu_description``,
    ``from . import watchdog``, ``import cosim.x as y``), anywhere in the file."""
    package = module.rsplit(".", 1)[0]
    bound = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[:len(parts) - node.level + 1] + ([base] if base else []))
            if not base.startswith("cosim"):
                continue
            for a in node.names:
                if _is_package(base) and _is_module(f"{base}.{a.name}"):
                    bound[a.asname or a.name] = f"{base}.{a.name}"
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("cosim") and a.asname:
                    bound[a.asname] = a.name
    return bound


@functools.cache
def _is_package(name: str) -> bool:
    spec = importlib.util.find_spec(name)
    return spec is not None and spec.submodule_search_locations is not None


@functools.cache
def _is_module(name: str) -> bool:
    return importlib.util.find_spec(name) is not None


def test_no_cosim_module_reads_a_private_name_of_another():
    """``module._name`` where ``module`` is another cosim module: none in cosim."""
    found = []
    for path in sorted((ROOT / "cosim").rglob("*.py")):
        rel = path.relative_to(ROOT).with_suffix("")
        module = ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
        tree = ast.parse(path.read_text(), str(path))
        bound = _imported_cosim_modules(tree, module)
        for node in ast.walk(tree):
            if isinstance(node, ast.Attribute) and node.attr.startswith("_") \
                    and not node.attr.startswith("__") and isinstance(node.value, ast.Name) \
                    and node.value.id in bound:
                found.append(f"{rel}:{node.lineno}: {ast.unparse(node)}")
    assert found == []
