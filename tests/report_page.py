"""Reading a report.html back: its table rows, images and text (standard library)."""
from __future__ import annotations

import re
from html.parser import HTMLParser

#: SI prefixes the report uses for energies
PREFIX_FACTORS = {"G": 1e9, "M": 1e6, "k": 1e3, "": 1.0}


class ReportPage(HTMLParser):
    """Rows by table (its id, or data-component) and row (data-key or data-variable)
    as cell texts; images and links (their attributes); the text."""

    def __init__(self, html: str):
        super().__init__(convert_charrefs=True)
        self.rows: dict[str, dict[str, list[str]]] = {}
        self.images: list[dict[str, str]] = []
        self.links: list[dict[str, str]] = []
        self.scripts: list[dict[str, str]] = []
        self.ids: list[str] = []  # element ids in document order
        self.text_parts: list[str] = []
        self._table: str | None = None
        self._row_key: str | None = None
        self._cell: list[str] | None = None
        self._cells: list[str] = []
        self.feed(html)

    def handle_starttag(self, tag, attrs):
        attributes = {k: v or "" for k, v in attrs}
        if "id" in attributes:
            self.ids.append(attributes["id"])
        if tag == "table":
            self._table = attributes.get("id") or attributes.get("data-component", "")
        elif tag == "tr":
            self._row_key = attributes.get("data-key") or attributes.get("data-variable")
            self._cells = []
        elif tag in ("td", "th"):
            self._cell = []
        elif tag == "img":
            self.images.append(attributes)
        elif tag == "link":
            self.links.append(attributes)
        elif tag == "script":
            self.scripts.append(attributes)

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self._cells.append(" ".join("".join(self._cell).split()))
            self._cell = None
        elif tag == "tr":
            if self._row_key and self._table is not None:
                self.rows.setdefault(self._table, {})[self._row_key] = self._cells
            self._row_key = None
        elif tag == "table":
            self._table = None

    def handle_data(self, data):
        self.text_parts.append(data)
        if self._cell is not None:
            self._cell.append(data)

    @property
    def text(self) -> str:
        return " ".join(" ".join(self.text_parts).split())


def shown_value(cells: list[str]) -> float:
    """The number a row shows (value and unit cells) in the unit of summary.json:
    ``11.1192`` ``MJ`` -> 11119200.0; ``0.5`` ``%`` -> 0.005."""
    number = float(cells[1])
    unit = cells[2]
    if unit == "%":
        return number / 100.0
    match = re.fullmatch(r"([GMk]?)(J|W)", unit)
    if match:
        return number * PREFIX_FACTORS[match.group(1)]
    return number
