"""Reading a report.html back with the standard library's html.parser (tests only)."""

from __future__ import annotations

import base64
from html.parser import HTMLParser


class ReportParser(HTMLParser):
    """Collects images (src), links (href) and tables (by id: rows of (text, title))."""

    def __init__(self) -> None:
        super().__init__()
        self.images: list[str] = []
        self.links: list[str] = []
        self.tables: dict[str, list[list[tuple[str, str | None]]]] = {}
        self.headings: list[str] = []
        self._table: str | None = None
        self._cell: list[str] | None = None
        self._title: str | None = None
        self._in_h2 = False

    def handle_starttag(self, tag, attrs):
        a = dict(attrs)
        if tag == "img":
            self.images.append(a["src"])
        elif tag == "a" and "href" in a:
            self.links.append(a["href"])
        elif tag == "table":
            self._table = a.get("id", f"table{len(self.tables)}")
            self.tables[self._table] = []
        elif tag == "tr" and self._table is not None:
            self.tables[self._table].append([])
        elif tag in ("td", "th"):
            self._cell, self._title = [], a.get("title")
        elif tag == "h2":
            self._in_h2 = True
            self.headings.append("")

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self.tables[self._table][-1].append(("".join(self._cell), self._title))
            self._cell = None
        elif tag == "table":
            self._table = None
        elif tag == "h2":
            self._in_h2 = False

    def handle_data(self, data):
        if self._cell is not None:
            self._cell.append(data)
        if self._in_h2:
            self.headings[-1] += data

    def table(self, ident: str) -> tuple[list[str], list[list[tuple[str, str | None]]]]:
        """Header texts and body rows of table ``ident``."""
        rows = self.tables[ident]
        return [text for text, _ in rows[0]], rows[1:]


def parse_report(path) -> ReportParser:
    """Parse ``path``; every image must be a data URI (checked by the callers)."""
    p = ReportParser()
    p.feed(path.read_text(encoding="utf-8"))
    return p


def decode_data_uri(src: str) -> tuple[str, bytes]:
    """``(mime type, bytes)`` of a ``data:...;base64,`` URI."""
    head, _, data = src.partition(",")
    assert head.startswith("data:") and head.endswith(";base64"), head
    return head[5:-7], base64.b64decode(data, validate=True)
