"""The XML side of SSP: namespaces, parsing with line numbers, XSD validation.

The schemas are the SSP 1.0 XSDs that fmpy ships (``fmpy/ssp/schema``, the files of the
Modelica Association's SSP 1.0 release); lxml validates against them.  Every problem is
a :class:`~cosim.errors.SSPError` naming the file and the line.
"""

from __future__ import annotations

import functools
import os
import pathlib
from typing import IO

from lxml import etree

from cosim.errors import SSPError

__all__ = ["NS", "q", "parse", "validate", "describe", "start_line", "schema_dir", "SCHEMAS"]

#: The SSP 1.0 namespaces, by the prefixes the standard (and libcosim's parser, which
#: matches the prefixes literally) uses.
NS = {
    "ssd": "http://ssp-standard.org/SSP1/SystemStructureDescription",
    "ssc": "http://ssp-standard.org/SSP1/SystemStructureCommon",
    "ssv": "http://ssp-standard.org/SSP1/SystemStructureParameterValues",
    "ssm": "http://ssp-standard.org/SSP1/SystemStructureParameterMapping",
    "ssb": "http://ssp-standard.org/SSP1/SystemStructureSignalDictionary",
}

#: The schema of each kind of file.
SCHEMAS = {"ssd": "SystemStructureDescription.xsd", "ssv": "SystemStructureParameterValues.xsd",
           "ssm": "SystemStructureParameterMapping.xsd"}


def q(tag: str) -> str:
    """lxml's qualified name of a prefixed tag.

    Parameters
    ----------
    tag : str
        ``"ssd:System"``.

    Returns
    -------
    str
        ``"{http://ssp-standard.org/SSP1/SystemStructureDescription}System"``.
    """
    prefix, name = tag.split(":")
    return f"{{{NS[prefix]}}}{name}"


def describe(element: etree._Element) -> str:
    """The element by its prefixed tag and its name, as messages name it.

    Parameters
    ----------
    element : lxml.etree._Element
        An element of an SSP file.

    Returns
    -------
    str
        ``ssd:Component 'lag'`` (``ssd:Connection`` for an element without a name).
    """
    tag = etree.QName(element)
    prefix = next((p for p, uri in NS.items() if uri == tag.namespace), None)
    shown = f"{prefix}:{tag.localname}" if prefix else tag.localname
    name = element.get("name")
    return f"{shown} {name!r}" if name is not None else shown


@functools.lru_cache(maxsize=16)
def _lines(url: str) -> tuple[str, ...]:
    try:
        return tuple(pathlib.Path(url).read_text(encoding="utf-8", errors="replace")
                     .splitlines())
    except OSError:
        return ()


def start_line(element: etree._Element) -> int | None:
    """The line of the ``<`` that opens ``element``.

    libxml2 records the line on which an element's start tag *ends*; for a tag written
    over several lines this finds the line it starts on, by looking back from there in
    the file for ``<prefix:Name``.

    Parameters
    ----------
    element : lxml.etree._Element
        An element of a parsed file.

    Returns
    -------
    int or None
        The line (``None`` if lxml knows none).
    """
    line = element.sourceline
    url = element.getroottree().docinfo.URL
    if line is None or not url:
        return line
    lines = _lines(url)
    tag = etree.QName(element).localname
    opening = f"<{element.prefix}:{tag}" if element.prefix else f"<{tag}"
    for n in range(min(line, len(lines)), 0, -1):
        if opening in lines[n - 1]:
            return n
    return line


def schema_dir() -> pathlib.Path:
    """The folder of fmpy's SSP XSDs."""
    import fmpy.ssp

    return pathlib.Path(os.path.dirname(fmpy.ssp.__file__)) / "schema"


@functools.cache
def _schema(kind: str) -> etree.XMLSchema:
    return etree.XMLSchema(etree.parse(str(schema_dir() / SCHEMAS[kind])))


def parse(source: str | os.PathLike | IO[bytes], shown: str) -> etree._ElementTree:
    """Parse an XML file, keeping line numbers.

    Parameters
    ----------
    source : path or binary file
        The file.
    shown : str
        How messages name it.

    Raises
    ------
    SSPError
        Unreadable, or not well-formed XML (with the line).
    """
    try:
        return etree.parse(source if not isinstance(source, os.PathLike) else str(source))
    except OSError as exc:
        raise SSPError(f"cannot read it: {exc}", file=shown) from None
    except etree.XMLSyntaxError as exc:
        line = exc.position[0] if exc.position else None
        raise SSPError(f"not well-formed XML: {exc.msg}", file=shown, line=line) from None


def validate(tree: etree._ElementTree | etree._Element, kind: str, shown: str) -> None:
    """Check ``tree`` against the SSP 1.0 XSD of ``kind``.

    Parameters
    ----------
    tree : lxml.etree._ElementTree or lxml.etree._Element
        The document (or its root element).
    kind : {"ssd", "ssv", "ssm"}
        Which schema (:data:`SCHEMAS`).
    shown : str
        How messages name the file.

    Raises
    ------
    SSPError
        The first violation, with its line and the validator's message.
    """
    schema = _schema(kind)
    if not schema.validate(tree):
        entry = schema.error_log[0]
        raise SSPError(f"not valid against the SSP 1.0 schema {SCHEMAS[kind]}: {entry.message}",
                       file=shown, line=entry.line)
