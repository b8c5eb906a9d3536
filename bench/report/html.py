"""report.html: report.md as one self-contained page, beside it.

The page is the report's Markdown turned into HTML (Python-Markdown, ``tables`` and
``toc``: a contents list, an id per heading), with

- the main figures interactive (:mod:`bench.report.html_figures`, plotly; plotly.js is
  inlined once in the head), every other image of the Markdown embedded as a ``data:``
  URI: the page reads no other file and needs no network;
- every table sortable (click a header: numbers by value, dashes and blanks last) and
  filterable (the box above it keeps the rows holding every word typed), by a few lines
  of JavaScript in the page itself.

Like report.md it holds no clock time of its own and fixed element ids, so the same
tables give the same bytes.
"""

from __future__ import annotations

import base64
import html
import re
import xml.etree.ElementTree as etree
from pathlib import Path

import markdown
import pandas as pd
import plotly.io as pio
import plotly.offline
from markdown.extensions import Extension
from markdown.treeprocessors import Treeprocessor

from bench.report.html_figures import interactive
from bench.store import atomic_write_bytes

HTML = "report.html"
_MIME = {".png": "image/png", ".svg": "image/svg+xml", ".jpg": "image/jpeg", ".jpeg": "image/jpeg",
         ".gif": "image/gif", ".webp": "image/webp"}  # fmt: skip
_CONFIG = {"displaylogo": False, "responsive": True, "scrollZoom": False}


def write_html(
    directory: str | Path,
    meta: dict,
    markdown_text: str,
    figure_list: list[tuple[str, Path]],
    summary: pd.DataFrame,
    steps: pd.DataFrame,
) -> Path:
    """Write DIR/report.html (atomically, see :func:`render_html`); return its path."""
    path = Path(directory) / HTML
    atomic_write_bytes(
        path, render_html(directory, meta, markdown_text, figure_list, summary, steps)
    )
    return path


def render_html(
    directory: str | Path,
    meta: dict,
    markdown_text: str,
    figure_list: list[tuple[str, Path]],
    summary: pd.DataFrame,
    steps: pd.DataFrame,
) -> bytes:
    """report.html's bytes from report.md's text, its figures (already written under
    DIR/figures/) and the frames they were drawn from (the main cells and their steps)."""
    directory = Path(directory)
    drawers = interactive(summary, steps) if figure_list else {}
    divs, titles = {}, []
    for title, path in figure_list:
        if path.name in drawers:
            stem = re.sub(r"[^A-Za-z0-9_-]+", "-", path.stem)
            fig = drawers[path.name]()
            div = pio.to_html(fig, full_html=False, include_plotlyjs=False, div_id=f"plot-{stem}",
                              config={**_CONFIG, "toImageButtonOptions": {"filename": stem}},
                              default_width="100%", default_height=f"{fig.layout.height}px")  # fmt: skip
            divs[f"{path.parent.name}/{path.name}"] = div
            titles.append(title)
    body, toc = _convert(markdown_text, directory, divs)
    return _page(meta, body, toc, titles, bool(divs)).encode()


class _Images(Treeprocessor):
    """Each image alone in its paragraph with an interactive version becomes that
    figure (stashed raw HTML); every other image becomes a ``data:`` URI of its file,
    or a note when the file is not in the run directory."""

    def __init__(self, md, directory: Path, divs: dict[str, str]):
        super().__init__(md)
        self.directory, self.divs = directory, divs

    def run(self, root):
        for parent in list(root.iter()):
            for index, child in enumerate(list(parent)):
                if child.tag == "p" and len(child) == 1 and child[0].tag == "img":
                    image = child[0]
                    lone = not (child.text or "").strip() and not (image.tail or "").strip()
                    div = self.divs.get(image.get("src", ""))
                    if lone and div is not None:
                        figure = etree.Element("div", {"class": "figure interactive"})
                        figure.text = self.md.htmlStash.store(div)
                        parent.remove(child)
                        parent.insert(index, figure)
        for parent in list(root.iter()):
            for index, child in enumerate(list(parent)):
                if child.tag == "img":
                    uri = self._data_uri(child.get("src", ""))
                    if uri is None:
                        note = etree.Element("em", {"class": "missing"})
                        note.text = f"[image not in the run directory: {child.get('alt', '')}]"
                        note.tail = child.tail
                        parent.remove(child)
                        parent.insert(index, note)
                    else:
                        child.set("src", uri)
                        child.set("loading", "eager")

    def _data_uri(self, src: str) -> str | None:
        if src.startswith("data:"):
            return src
        if re.match(r"^[a-z][a-z0-9+.-]*:", src, re.IGNORECASE) or src.startswith("//"):
            return None  # a URL: the page reads nothing from the network
        path = (self.directory / src).resolve()
        if path.suffix.lower() not in _MIME or not path.is_file():
            return None
        encoded = base64.b64encode(path.read_bytes()).decode("ascii")
        return f"data:{_MIME[path.suffix.lower()]};base64,{encoded}"


class _ImagesExtension(Extension):
    def __init__(self, directory: Path, divs: dict[str, str]):
        super().__init__()
        self.directory, self.divs = directory, divs

    def extendMarkdown(self, md):  # Python-Markdown's name
        # After the inline patterns made the <img> elements (priority 20), before prettify.
        md.treeprocessors.register(_Images(md, self.directory, self.divs), "ndqp_images", 15)


def _convert(text: str, directory: Path, divs: dict[str, str]) -> tuple[str, str]:
    """The body's HTML and the contents list's."""
    md = markdown.Markdown(
        extensions=["tables", "toc", _ImagesExtension(directory, divs)],
        extension_configs={"toc": {"toc_depth": "2-3", "permalink": False}},
        output_format="html",
    )
    body = md.convert(text)
    return body, md.toc


def _page(meta: dict, body: str, toc: str, interactive_titles: list[str], with_plotly: bool) -> str:
    name = html.escape(str(meta.get("matrix_name", "")))
    if interactive_titles:
        listed = "; ".join(html.escape(t) for t in interactive_titles)
        figures_note = (
            f"Interactive figures (hover for values, drag to zoom, double-click to reset, click a "
            f"legend entry to hide a line): {listed}. The other figures are the report's PNG images."
        )
    else:
        figures_note = "The figures are the report's PNG images."
    about = (
        '<p class="about">This page is report.md in one self-contained file: it reads no other '
        "file and needs no network. Sort a table by clicking a column header (again to reverse; "
        "numbers by value, dashes and blanks last); type in the box above a table to keep the "
        f"rows that hold every word typed. {figures_note}</p>"
    )
    body = re.sub(r"(</h1>)", lambda m: m.group(1) + "\n" + about, body, count=1)
    if "</h1>" not in body:
        body = about + body
    script = (
        f'<script type="text/javascript" id="plotly-js">{plotly.offline.get_plotlyjs()}</script>\n'
        if with_plotly
        else ""
    )
    return (
        "<!DOCTYPE html>\n"
        '<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
        f"<title>ndqp-bench report: {name}</title>\n"
        '<link rel="icon" href="data:,">\n'
        f"<style>{_CSS}</style>\n{script}</head>\n<body>\n"
        f'<nav id="contents"><p class="contents-title">Contents</p>\n{toc}</nav>\n'
        f'<main id="report">\n{body}\n</main>\n'
        f'<script type="text/javascript">{_TABLE_JS}</script>\n</body>\n</html>\n'
    )


_CSS = """
:root { --line: #d0d4da; --muted: #5a6270; --head: #f1f3f6; }
* { box-sizing: border-box; }
body { margin: 0; font: 15px/1.5 "DejaVu Sans", "Segoe UI", Helvetica, Arial, sans-serif;
  color: #1d232b; background: #fff; display: flex; align-items: flex-start; }
#contents { position: sticky; top: 0; flex: 0 0 17rem; max-height: 100vh; overflow-y: auto;
  padding: 1rem 0.8rem; border-right: 1px solid var(--line); background: #fafbfc; font-size: 13px; }
#contents ul { list-style: none; margin: 0; padding-left: 0.9rem; }
#contents > .toc > ul { padding-left: 0; }
#contents a { color: #1f4f8f; text-decoration: none; display: block; padding: 1px 0; }
#contents a:hover { text-decoration: underline; }
.contents-title { font-weight: bold; margin: 0 0 0.4rem; }
main { flex: 1 1 auto; min-width: 0; padding: 1rem 2rem 4rem; max-width: 90rem; }
h1 { font-size: 1.7rem; margin-top: 0.4rem; }
h2 { border-bottom: 1px solid var(--line); padding-bottom: 0.2rem; margin-top: 2.2rem; }
h3 { margin-top: 1.6rem; }
code { background: #f2f4f7; padding: 0 0.25em; border-radius: 3px; font-size: 0.92em; }
.about { color: var(--muted); border-left: 3px solid #8fb3e0; padding: 0.3rem 0.8rem;
  background: #f5f8fc; }
img { max-width: 100%; height: auto; border: 1px solid #eceef1; }
.figure.interactive { border: 1px solid #eceef1; margin: 0.5rem 0 1rem; }
.missing { color: #a33; }
.table-wrap { overflow-x: auto; margin: 0.4rem 0 1.2rem; }
.table-tools { display: flex; gap: 0.8rem; align-items: center; margin-top: 0.6rem; font-size: 13px;
  color: var(--muted); }
.table-filter { font: inherit; padding: 2px 6px; width: 16rem; border: 1px solid var(--line);
  border-radius: 3px; }
table { border-collapse: collapse; font-size: 13px; }
th, td { border: 1px solid var(--line); padding: 3px 8px; vertical-align: top; }
thead th { background: var(--head); cursor: pointer; user-select: none; white-space: nowrap;
  position: sticky; top: 0; }
thead th::after { content: " \\2195"; color: #a0a7b2; font-size: 0.85em; }
thead th[aria-sort="ascending"]::after { content: " \\25B2"; color: #1f4f8f; }
thead th[aria-sort="descending"]::after { content: " \\25BC"; color: #1f4f8f; }
td.short { white-space: nowrap; }
tbody tr:nth-child(even) { background: #fafbfc; }
tbody tr:hover { background: #eef4fb; }
@media (max-width: 60rem) { body { display: block; } #contents { position: static;
  max-height: none; border-right: none; border-bottom: 1px solid var(--line); } }
"""

_TABLE_JS = r"""
(function () {
  "use strict";
  var NUMBER = /^[+-]?(?:\d+\.?\d*|\.\d+)(?:e[+-]?\d+)?/i;
  // A cell's sort key: null (dash or blank: always last), a number, or the text.
  function key(text) {
    var t = text.replace(/\s+/g, " ").trim();
    if (t === "" || /^[\u2013\u2014-]+$/.test(t)) { return null; }
    var m = t.match(NUMBER);
    if (m) {
      var rest = t.slice(m[0].length);
      if (rest === "" || /^[\s(\[%]/.test(rest)) { return parseFloat(m[0]); }
    }
    return t.toLowerCase();
  }
  function compare(a, b) {
    var an = typeof a === "number", bn = typeof b === "number";
    if (an && bn) { return a - b; }
    if (an !== bn) { return an ? -1 : 1; }
    return a.localeCompare(b, undefined, {numeric: true});
  }
  function sortBy(table, column, th) {
    var body = table.tBodies[0];
    var descending = th.getAttribute("aria-sort") === "ascending";
    var rows = Array.prototype.slice.call(body.rows);
    var keyed = rows.map(function (row) {
      var cell = row.cells[column];
      return {row: row, key: key(cell ? cell.textContent : ""), index: +row.dataset.index};
    });
    keyed.sort(function (x, y) {
      if (x.key === null || y.key === null) {
        if (x.key === y.key) { return x.index - y.index; }
        return x.key === null ? 1 : -1;
      }
      var c = compare(x.key, y.key);
      if (descending) { c = -c; }
      return c !== 0 ? c : x.index - y.index;
    });
    keyed.forEach(function (k) { body.appendChild(k.row); });
    Array.prototype.forEach.call(table.tHead.rows[0].cells, function (h) {
      h.removeAttribute("aria-sort");
    });
    th.setAttribute("aria-sort", descending ? "descending" : "ascending");
  }
  function filter(table, input, count) {
    var words = input.value.toLowerCase().split(/\s+/).filter(Boolean);
    var rows = table.tBodies[0].rows, shown = 0;
    Array.prototype.forEach.call(rows, function (row) {
      var text = row.textContent.toLowerCase();
      var keep = words.every(function (w) { return text.indexOf(w) !== -1; });
      row.hidden = !keep;
      if (keep) { shown += 1; }
    });
    count.textContent = shown + " of " + rows.length + " rows";
  }
  Array.prototype.forEach.call(document.querySelectorAll("main table"), function (table, n) {
    if (!table.tHead || !table.tBodies.length) { return; }
    Array.prototype.forEach.call(table.tBodies[0].rows, function (row, i) {
      row.dataset.index = i;
      Array.prototype.forEach.call(row.cells, function (cell) {  // short: on one line
        if (cell.textContent.length <= 24) { cell.classList.add("short"); }
      });
    });
    var tools = document.createElement("div");
    tools.className = "table-tools";
    var input = document.createElement("input");
    input.type = "search";
    input.className = "table-filter";
    input.placeholder = "Filter rows\u2026";
    input.setAttribute("aria-label", "Filter the rows of the table below");
    input.id = "filter-" + n;
    var count = document.createElement("span");
    count.className = "table-count";
    tools.appendChild(input);
    tools.appendChild(count);
    var wrap = document.createElement("div");
    wrap.className = "table-wrap";
    table.parentNode.insertBefore(tools, table);
    table.parentNode.insertBefore(wrap, table);
    wrap.appendChild(table);
    table.id = table.id || "table-" + n;
    input.addEventListener("input", function () { filter(table, input, count); });
    filter(table, input, count);
    Array.prototype.forEach.call(table.tHead.rows[0].cells, function (th, column) {
      th.title = "Sort by this column";
      th.addEventListener("click", function () { sortBy(table, column, th); });
    });
  });
})();
"""
