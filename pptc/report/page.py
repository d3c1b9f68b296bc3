"""One HTML file that opens offline: styles, scripts, plots and images inlined.

A page is a list of sections (HTML text) and Bokeh models; :func:`render` writes them with
BokehJS inlined once (only its core bundle, about 1.3 MB: no widgets, tables or MathJax) and the
small script of the project's own tables (:data:`TABLE_SCRIPT`: sort by a column, filter by
words). Nothing refers to a server: no ``src`` or ``href`` leaves the file.
"""

from __future__ import annotations

import base64
import html
import math
from pathlib import Path

__all__ = ["Page", "esc", "number", "table", "image", "TABLE_SCRIPT"]

STYLE = """
body{font-family:system-ui,-apple-system,'Segoe UI',sans-serif;margin:1.5em auto;max-width:1200px;color:#222;
padding:0 1em}
h1{font-size:1.5em;margin-bottom:.2em}h2{font-size:1.2em;margin-top:1.6em;border-bottom:1px solid #ddd}
.status{font-size:1.1em;padding:.6em .8em;border-radius:4px;margin:.8em 0}
.status.ok{background:#e6f4ea;border-left:5px solid #2e7d32}
.status.bad{background:#fdecea;border-left:5px solid #c62828}
.status.warn{background:#fff4e5;border-left:5px solid #ef6c00}
table{border-collapse:collapse;margin:.5em 0;font-size:.9em}
th,td{max-width:32em;overflow-wrap:anywhere;border:1px solid #ddd;padding:.25em .5em;text-align:left;vertical-align:top}
th{background:#f4f4f4}td.n{text-align:right;font-variant-numeric:tabular-nums}
table.sortable th{cursor:pointer;user-select:none}table.sortable th:after{content:' \\2195';color:#aaa}
tr.held td:first-child{border-left:4px solid #2e7d32}tr.failed td:first-child{border-left:4px solid #c62828}
.filter{margin:.4em 0;padding:.3em;width:24em}.muted{color:#777}code{font-size:.9em}
img.figure{max-width:100%;border:1px solid #eee;margin:.3em 0}.plot{margin:.6em 0}
.scroll{overflow-x:auto;max-height:40em;overflow-y:auto}
"""

TABLE_SCRIPT = """
(function(){
function key(cell){var t=cell.getAttribute('data-v');if(t===null)t=cell.textContent;
 var x=parseFloat(t);return (t!==''&&isFinite(x)&&String(x)!=='NaN'&&/^\\s*[-+]?[0-9.]/.test(t))?[0,x]:[1,t.toLowerCase()];}
function sort(table,col){var body=table.tBodies[0];var rows=Array.prototype.slice.call(body.rows);
 var dir=table.getAttribute('data-col')==String(col)&&table.getAttribute('data-dir')=='1'?-1:1;
 rows.sort(function(a,b){var p=key(a.cells[col]),q=key(b.cells[col]);
  if(p[0]!=q[0])return p[0]-q[0];return (p[1]<q[1]?-1:p[1]>q[1]?1:0)*dir;});
 rows.forEach(function(r){body.appendChild(r);});table.setAttribute('data-col',col);table.setAttribute('data-dir',dir);}
function filter(table,text){var words=text.toLowerCase().split(/\\s+/).filter(Boolean);var shown=0;
 Array.prototype.forEach.call(table.tBodies[0].rows,function(r){var t=r.textContent.toLowerCase();
  var ok=words.every(function(w){return t.indexOf(w)>=0;});r.style.display=ok?'':'none';if(ok)shown++;});
 var c=document.getElementById(table.id+'-count');if(c)c.textContent=shown+' of '+table.tBodies[0].rows.length+' shown';}
document.querySelectorAll('table.sortable').forEach(function(table){
 Array.prototype.forEach.call(table.tHead.rows[0].cells,function(th,i){th.addEventListener('click',function(){sort(table,i);});});
 var box=document.getElementById(table.id+'-filter');
 if(box){box.addEventListener('input',function(){filter(table,box.value);});filter(table,box.value);}});
})();
"""


def esc(text) -> str:
    """``text`` as HTML text (quotes too)."""
    return html.escape(str(text), quote=True)


def number(value, digits: int = 4) -> str:
    """A value for a table cell: a float to ``digits`` significant digits, '-' for None."""
    if value is None or value == "":
        return "-"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return "NaN" if math.isnan(value) else f"{value:.{digits}g}"
    return str(value)


def _cell(value) -> str:
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return f'<td class="n" data-v="{esc(repr(value))}">{esc(number(value))}</td>'
    if isinstance(value, tuple):            # (html, sort key): a cell already written
        return f'<td data-v="{esc(value[1])}">{value[0]}</td>'
    return f"<td>{esc(number(value))}</td>"


def table(header, rows, table_id: str | None = None, row_classes=None) -> str:
    """An HTML table; with ``table_id`` sortable (click a header) and filtered by a box above it.

    A cell that is a tuple ``(html, key)`` is written as given (a link), sorted by ``key``."""
    head = "".join(f"<th>{esc(h)}</th>" for h in header)
    classes = list(row_classes or [""] * len(rows))
    body = "".join(f'<tr class="{c}">' + "".join(_cell(v) for v in row) + "</tr>" for row, c in zip(rows, classes))
    if table_id is None:
        return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"
    return (f'<div><input class="filter" id="{table_id}-filter" placeholder="filter: words that a row must hold" '
            f'type="search"> <span class="muted" id="{table_id}-count"></span></div><div class="scroll">'
            f'<table class="sortable" id="{table_id}"><thead><tr>{head}</tr></thead><tbody>{body}</tbody>'
            f"</table></div>")


def image(path: Path, alt: str) -> str:
    """A PNG of the folder, inlined (a data URL), or '' when it cannot be read."""
    try:
        data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
    except OSError:
        return ""
    return f'<img class="figure" alt="{esc(alt)}" src="data:image/png;base64,{data}">'


class Page:
    """A report being put together: sections of HTML and Bokeh plots, in order."""

    def __init__(self, title: str) -> None:
        self.title = title
        self.parts: list = []           # str (HTML) or a Bokeh model

    def add(self, text: str) -> None:
        self.parts.append(text)

    def section(self, heading: str, text: str = "") -> None:
        self.parts.append(f"<h2>{esc(heading)}</h2>{text}")

    def plot(self, model) -> None:
        self.parts.append(model)

    @property
    def plots(self) -> int:
        return sum(1 for p in self.parts if not isinstance(p, str))

    def render(self) -> str:
        """The whole page, one self-contained HTML document."""
        from bokeh.embed import components
        from bokeh.resources import Resources

        models = [p for p in self.parts if not isinstance(p, str)]
        script, made = components(models) if models else ("", ())
        divs = iter(list(made))
        body = "".join(p if isinstance(p, str) else f'<div class="plot">{next(divs)}</div>' for p in self.parts)
        bokeh_js = Resources(mode="inline", components=["bokeh"]).render_js() if models else ""
        return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8"><title>{esc(self.title)}</title>'
                f'<meta name="viewport" content="width=device-width, initial-scale=1"><style>{STYLE}</style>'
                f"{bokeh_js}{script}</head><body>{body}<script>{TABLE_SCRIPT}</script></body></html>\n")
