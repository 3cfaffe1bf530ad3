"""Copies of an FMU with its model description edited or members left out: the FMUs
that a tool wrote wrongly, or that ship no binary, made from the ones the suite builds."""

from __future__ import annotations

import pathlib
import zipfile
from collections.abc import Callable

DESCRIPTION = "modelDescription.xml"


def edit_description(src: str | pathlib.Path, dst: str | pathlib.Path,
                     edit: Callable[[str], str]) -> pathlib.Path:
    """``dst``: a copy of the FMU ``src`` with ``edit(text) -> text`` applied to its
    model description, every other member (the binaries) unchanged."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            data = zin.read(item.filename)
            if item.filename == DESCRIPTION:
                data = edit(data.decode()).encode()
            zout.writestr(item, data)
    return pathlib.Path(dst)


def replace_in_description(src: str | pathlib.Path, dst: str | pathlib.Path, old: str,
                           new: str) -> pathlib.Path:
    """:func:`edit_description` replacing every ``old`` by ``new``; asserts that the
    model description has ``old`` (an edit that changes nothing would test nothing)."""
    def edit(text: str) -> str:
        assert old in text, f"{src}: {DESCRIPTION} has no {old!r}"
        return text.replace(old, new)

    return edit_description(src, dst, edit)


def without_members(src: str | pathlib.Path, dst: str | pathlib.Path,
                    prefixes: tuple[str, ...]) -> pathlib.Path:
    """``dst``: a copy of the FMU ``src`` without the members whose names start with
    one of ``prefixes`` (``("binaries/",)``: an FMU shipping only its sources)."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            if not item.filename.startswith(prefixes):
                zout.writestr(item, zin.read(item.filename))
    return pathlib.Path(dst)
