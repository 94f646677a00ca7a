"""Reading a report.html back: its table rows, images and text (standard library)."""
from __future__ import annotations

import re
from html.parser import HTMLParser

#: SI prefixes the report uses for energies
PREFIX_FACTORS = {"G": 1e9, "M": 1e6, "k": 1e3, "": 1.0}
#: the attributes that name a table row: a summary key, a variable, a study's run
ROW_KEYS = ("data-key", "data-variable", "data-run")


class ReportPage(HTMLParser):
    """Rows by table (its id, or data-component) and row (data-key, data-variable or
    data-run; a study's error line under run N as "error of N") as cell texts, with the
    attributes of each row and cell, and of each table's header cells; images, links and
    anchors (their attributes); the text."""

    def __init__(self, html: str):
        super().__init__(convert_charrefs=True)
        self.rows: dict[str, dict[str, list[str]]] = {}
        self.row_attributes: dict[str, dict[str, dict[str, str]]] = {}
        self.cell_attributes: dict[str, dict[str, list[dict[str, str]]]] = {}
        self.header_attributes: dict[str, list[dict[str, str]]] = {}
        self.images: list[dict[str, str]] = []
        self.links: list[dict[str, str]] = []
        self.anchors: list[dict[str, str]] = []
        self.scripts: list[dict[str, str]] = []
        self.ids: list[str] = []  # element ids in document order
        self.text_parts: list[str] = []
        self._table: str | None = None
        self._row_key: str | None = None
        self._cell: list[str] | None = None
        self._cells: list[str] = []
        self._row: dict[str, str] = {}
        self._cells_attributes: list[dict[str, str]] = []
        self._in_head = False
        self.feed(html)

    def handle_starttag(self, tag, attrs):
        attributes = {k: v or "" for k, v in attrs}
        if "id" in attributes:
            self.ids.append(attributes["id"])
        if tag == "table":
            self._table = attributes.get("id") or attributes.get("data-component", "")
        elif tag == "tr":
            self._row_key = next((attributes[k] for k in ROW_KEYS if attributes.get(k)), None)
            if attributes.get("data-error-of"):
                self._row_key = "error of " + attributes["data-error-of"]
            self._row = attributes
            self._cells = []
            self._cells_attributes = []
        elif tag == "thead":
            self._in_head = True
        elif tag in ("td", "th"):
            self._cell = []
            self._cells_attributes.append(attributes)
            if self._in_head and self._table is not None:
                self.header_attributes.setdefault(self._table, []).append(attributes)
        elif tag == "img":
            self.images.append(attributes)
        elif tag == "link":
            self.links.append(attributes)
        elif tag == "a":
            self.anchors.append(attributes)
        elif tag == "script":
            self.scripts.append(attributes)

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            self._cells.append(" ".join("".join(self._cell).split()))
            self._cell = None
        elif tag == "tr":
            if self._row_key and self._table is not None:
                self.rows.setdefault(self._table, {})[self._row_key] = self._cells
                self.row_attributes.setdefault(self._table, {})[self._row_key] = self._row
                self.cell_attributes.setdefault(self._table, {})[self._row_key] = self._cells_attributes
            self._row_key = None
        elif tag == "thead":
            self._in_head = False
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
