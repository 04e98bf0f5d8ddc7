"""Render a results folder as one self-contained HTML page.

The page is plain HTML with inline CSS: every figure is embedded as a PNG ``data:`` URI
(:mod:`pavedem.report.embed`), nothing is fetched from a network and no script runs, so the file can be mailed,
archived and opened offline. Links to the underlying files (CSV tables, run records and their manifests) are
relative to the page, so they work while the page stays next to its results folder.

What is on the page is found, not assumed (:mod:`pavedem.report.collect`): the headline figures, then one
section per stage folder (``1_images``, ``2_database``, ...), each with its main figures, a line on what each
shows and its key tables, then a card per scenario run record. A stage that is missing is simply not there;
a file that cannot be read is named in a note instead of a broken image.
"""

from __future__ import annotations

import html
import math
import os
import time
import urllib.parse
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pavedem.report.embed import embed_png
from pavedem.staging import final_path

__all__ = [
    "Figure",
    "Gallery",
    "Pairs",
    "Table",
    "Facts",
    "Note",
    "Links",
    "Text",
    "RecordCard",
    "Section",
    "Page",
    "render",
    "fmt",
]


# ------------------------------------------------------------------------------------------------ the page model
@dataclass
class Figure:
    """One PNG with its caption (what it shows)."""

    path: Path
    caption: str = ""
    title: str = ""
    max_width: int = 1400


@dataclass
class Gallery:
    """A grid of small figures, each with a caption."""

    items: list[tuple[Path, str]]
    title: str = ""
    caption: str = ""
    max_width: int = 560


@dataclass
class Pairs:
    """Rows of figures shown side by side (e.g. before / after abrasion)."""

    columns: list[str]
    rows: list[tuple[str, list[Path | None]]]
    title: str = ""
    caption: str = ""
    max_width: int = 640


@dataclass
class Table:
    """A table of values (numbers formatted by :func:`fmt`)."""

    header: list[str]
    rows: list[list[Any]]
    title: str = ""
    caption: str = ""
    link: Path | None = None
    total_rows: int | None = None


@dataclass
class Facts:
    """Label / value pairs shown as a compact grid."""

    items: list[tuple[str, Any]]
    title: str = ""


@dataclass
class Note:
    """A remark (e.g. a file that could not be read)."""

    text: str


@dataclass
class Links:
    """A line of text with links to files: ``prefix`` then each ``(path, text)``, then ``suffix``."""

    prefix: str
    items: list[tuple[Path, str]]
    suffix: str = ""


@dataclass
class Text:
    """Preformatted text in a collapsible block."""

    title: str
    text: str


@dataclass
class RecordCard:
    """A scenario run record: name, hash, seed, figures table, its PNGs and links."""

    path: Path
    manifest: dict[str, Any]
    captions: dict[str, str] = field(default_factory=dict)
    figure_keys: Sequence[str] | None = None
    collapsed: bool = False
    summary: str = ""


@dataclass
class Section:
    """One stage (or folder) of the results."""

    id: str
    title: str
    intro: str = ""
    path: Path | None = None
    blocks: list[Any] = field(default_factory=list)
    seconds: float | None = None


@dataclass
class Headline:
    """A figure for the top of the page."""

    label: str
    value: str
    detail: str = ""


@dataclass
class Page:
    """Everything the page shows."""

    title: str
    root: Path
    out_dir: Path
    headlines: list[Headline] = field(default_factory=list)
    facts: list[tuple[str, Any]] = field(default_factory=list)
    timings: list[tuple[str, float]] = field(default_factory=list)
    sections: list[Section] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    appendix: list[Any] = field(default_factory=list)


# ------------------------------------------------------------------------------------------------ formatting
def fmt(v: Any) -> str:
    """A value as table text: 4 significant digits for floats, yes/no for booleans, '-' for missing."""
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "n/a"
        if math.isinf(v):
            return "∞" if v > 0 else "−∞"
        return f"{v:.4g}"
    if isinstance(v, dict):
        return ", ".join(f"{k}: {fmt(x)}" for k, x in v.items())
    if isinstance(v, (list, tuple)):
        if len(v) > 8:
            return ", ".join(fmt(x) for x in v[:8]) + f", … ({len(v)} values)"
        return ", ".join(fmt(x) for x in v)
    return str(v)


def _e(text: Any) -> str:
    return html.escape(str(text), quote=True)


def _label(key: str) -> str:
    """``particles_per_s`` -> ``particles per s``."""
    return key.replace("_", " ")


# ------------------------------------------------------------------------------------------------ rendering
_CSS = """
:root { --fg:#1d232a; --muted:#5b6670; --line:#d9dee3; --bg:#ffffff; --panel:#f5f7f9; --accent:#1f5f8b;
        --ok:#1b7a3d; --bad:#b3261e; }
* { box-sizing: border-box; }
body { margin:0; font: 15px/1.45 system-ui, -apple-system, "Segoe UI", Roboto, "DejaVu Sans", sans-serif;
       color:var(--fg); background:var(--bg); }
header { background:#17324a; color:#fff; padding:20px 32px 16px; }
header h1 { margin:0 0 4px; font-size:24px; font-weight:600; }
header .sub { color:#c7d6e3; font-size:13px; }
main { max-width:1480px; margin:0 auto; padding:8px 32px 40px; }
nav { margin:14px 0 6px; font-size:14px; display:flex; flex-wrap:wrap; gap:4px 16px; }
nav a { white-space:nowrap; }
a { color:var(--accent); }
h2 { font-size:20px; margin:34px 0 6px; padding-top:14px; border-top:2px solid var(--line); }
h3 { font-size:16px; margin:20px 0 6px; }
h4 { font-size:14px; margin:14px 0 4px; }
p.intro { margin:4px 0 10px; color:var(--muted); max-width:1100px; }
.headlines { display:grid; grid-template-columns:repeat(auto-fill,minmax(190px,1fr)); gap:10px; margin:16px 0; }
.headline { background:var(--panel); border:1px solid var(--line); border-radius:6px; padding:10px 12px; }
.headline .v { font-size:22px; font-weight:650; }
.headline .l { font-size:13px; color:var(--muted); }
.headline .d { font-size:12px; color:var(--muted); margin-top:2px; }
.facts { display:grid; grid-template-columns:repeat(auto-fill,minmax(260px,1fr)); gap:2px 18px; margin:6px 0 10px;
         font-size:13px; }
.facts div { border-bottom:1px dotted var(--line); padding:2px 0; overflow-wrap:anywhere; }
.facts span.k { color:var(--muted); }
figure { margin:10px 0 18px; }
figure img { max-width:100%; height:auto; border:1px solid var(--line); background:#fff; }
figcaption { font-size:13px; color:var(--muted); margin-top:4px; max-width:1100px; }
figcaption b { color:var(--fg); }
.grid { display:grid; grid-template-columns:repeat(auto-fill,minmax(320px,1fr)); gap:12px; }
.grid figure { margin:0; }
table { border-collapse:collapse; font-size:13px; margin:6px 0 4px; }
th, td { border:1px solid var(--line); padding:3px 8px; text-align:left; vertical-align:top; }
th { background:var(--panel); font-weight:600; }
td.n { text-align:right; font-variant-numeric:tabular-nums; }
.tablewrap { overflow-x:auto; max-width:100%; }
.pairs { display:grid; grid-template-columns:repeat(auto-fill,minmax(560px,1fr)); gap:8px 18px; }
.pair h4 { margin:6px 0 2px; }
.pairrow { display:grid; grid-template-columns:1fr 1fr; gap:6px; }
.pairrow figure { margin:0; }
.pairrow img { width:100%; }
.ok { color:var(--ok); font-weight:600; } .bad { color:var(--bad); font-weight:600; }
.card { border:1px solid var(--line); border-radius:6px; padding:10px 16px; margin:14px 0; background:#fbfcfd; }
.card h4 { margin-top:4px; font-size:15px; }
details.card > summary { padding:2px 0; }
.note { font-size:13px; color:#7a4b00; background:#fff6e0; border-left:3px solid #e0a800; padding:4px 10px;
        margin:6px 0; }
details { margin:8px 0; } summary { cursor:pointer; color:var(--accent); }
pre { background:var(--panel); padding:10px; font-size:12px; overflow-x:auto; border:1px solid var(--line); }
code { font-size:12px; }
footer { color:var(--muted); font-size:12px; margin-top:40px; border-top:1px solid var(--line); padding-top:8px; }
"""


class _Renderer:
    def __init__(self, page: Page) -> None:
        self.page = page
        self.out: list[str] = []
        self.images = 0
        self.image_bytes = 0

    # links -----------------------------------------------------------------------------------------------
    def href(self, path: Path) -> str:
        rel = os.path.relpath(Path(path).resolve(), self.page.out_dir.resolve())
        return urllib.parse.quote(Path(rel).as_posix() + ("/" if Path(path).is_dir() else ""))

    def link(self, path: Path, text: str | None = None) -> str:
        return f'<a href="{self.href(path)}">{_e(text if text is not None else Path(path).name)}</a>'

    def display(self, path: Path) -> str:
        try:
            return Path(path).resolve().relative_to(self.page.root.resolve()).as_posix()
        except ValueError:
            return str(path)

    # images ----------------------------------------------------------------------------------------------
    def img(self, path: Path, alt: str, max_width: int) -> str | None:
        im, why = embed_png(path, max_width=max_width)
        if im is None:
            self.page.notes.append(f"{self.display(path)}: {why}; not shown")
            return None
        self.images += 1
        self.image_bytes += im.nbytes
        return (
            f'<img src="{im.uri}" width="{im.width}" height="{im.height}" alt="{_e(alt)}" '
            f'title="{_e(self.display(path))} ({im.original_width}x{im.original_height} px)">'
        )

    # blocks ----------------------------------------------------------------------------------------------
    def block(self, b: Any) -> str:
        if isinstance(b, Figure):
            return self.figure(b)
        if isinstance(b, Gallery):
            return self.gallery(b)
        if isinstance(b, Pairs):
            return self.pairs(b)
        if isinstance(b, Table):
            return self.table(b)
        if isinstance(b, Facts):
            return self.facts(b)
        if isinstance(b, Note):
            return f'<div class="note">{_e(b.text)}</div>'
        if isinstance(b, Links):
            links = " · ".join(self.link(p, t) for p, t in b.items)
            return f'<p class="intro">{_e(b.prefix)} {links}{_e(b.suffix)}</p>'
        if isinstance(b, Text):
            return f"<details><summary>{_e(b.title)}</summary><pre>{_e(b.text)}</pre></details>"
        if isinstance(b, RecordCard):
            return self.card(b)
        raise TypeError(f"unknown report block {type(b).__name__}")

    def figure(self, f: Figure) -> str:
        tag = self.img(f.path, f.title or f.path.stem, f.max_width)
        if tag is None:
            return ""
        cap = f"<b>{_e(f.title)}.</b> " if f.title else ""
        cap += _e(f.caption) + f' <span class="src">({self.link(f.path, self.display(f.path))})</span>'
        return f"<figure>{tag}<figcaption>{cap}</figcaption></figure>"

    def gallery(self, g: Gallery) -> str:
        cells = []
        for path, cap in g.items:
            tag = self.img(path, cap or path.stem, g.max_width)
            if tag is not None:
                cells.append(f"<figure>{tag}<figcaption>{_e(cap)} ({self.link(path)})</figcaption></figure>")
        if not cells:
            return ""
        head = f"<h3>{_e(g.title)}</h3>" if g.title else ""
        cap = f'<p class="intro">{_e(g.caption)}</p>' if g.caption else ""
        return f'{head}{cap}<div class="grid">{"".join(cells)}</div>'

    def pairs(self, p: Pairs) -> str:
        cells = []
        for label, paths in p.rows:
            imgs = []
            for path, col in zip(paths, p.columns, strict=True):
                tag = self.img(path, f"{label}, {col}", p.max_width) if path is not None else None
                if path is None or not tag:
                    imgs.append("<figure></figure>")
                else:
                    imgs.append(
                        f"<figure>{tag}<figcaption>{_e(col)} ({self.link(path, 'full size')})</figcaption></figure>"
                    )
            cells.append(f'<div class="pair"><h4>{_e(label)}</h4><div class="pairrow">{"".join(imgs)}</div></div>')
        if not cells:
            return ""
        title = f"<h3>{_e(p.title)}</h3>" if p.title else ""
        cap = f'<p class="intro">{_e(p.caption)}</p>' if p.caption else ""
        return f'{title}{cap}<div class="pairs">{"".join(cells)}</div>'

    def table(self, t: Table) -> str:
        if not t.rows:
            return ""
        head = "".join(f"<th>{_e(h)}</th>" for h in t.header)
        body = []
        for row in t.rows:
            cells = []
            for v in row:
                cls = ' class="n"' if isinstance(v, (int, float)) and not isinstance(v, bool) else ""
                if isinstance(v, bool):
                    cls = f' class="{"ok" if v else "bad"}"'
                cells.append(f"<td{cls}>{_e(fmt(v))}</td>")
            body.append(f"<tr>{''.join(cells)}</tr>")
        title = f"<h3>{_e(t.title)}</h3>" if t.title else ""
        cap = _e(t.caption)
        if t.total_rows is not None and t.total_rows > len(t.rows):
            cap += f" (first {len(t.rows)} of {t.total_rows} rows)"
        if t.link is not None:
            cap += f" ({self.link(t.link, self.display(t.link))})"
        cap_html = f'<p class="intro">{cap}</p>' if cap.strip() else ""
        return f'{title}{cap_html}<div class="tablewrap"><table><tr>{head}</tr>{"".join(body)}</table></div>'

    def facts(self, f: Facts) -> str:
        if not f.items:
            return ""
        title = f"<h4>{_e(f.title)}</h4>" if f.title else ""
        cells = "".join(f'<div><span class="k">{_e(k)}:</span> {_e(fmt(v))}</div>' for k, v in f.items)
        return f'{title}<div class="facts">{cells}</div>'

    def card(self, c: RecordCard) -> str:
        m = c.manifest
        scen = m.get("scenario")
        if not isinstance(scen, dict):
            scen = {}
        name = scen.get("name") or c.path.name
        sha = str(m.get("scenario_sha256", ""))
        facts = [
            ("record", c.path.name),
            ("scenario sha256", sha[:16] + ("…" if len(sha) > 16 else "")),
            ("seed", m.get("seed")),
            ("created", m.get("created_utc")),
            ("wall time [s]", m.get("wall_s")),
            ("threads", m.get("threads")),
            ("git revision", m.get("git_revision")),
            ("pavedem", m.get("pavedem_version")),
        ]
        if scen.get("description"):
            facts.insert(1, ("description", scen["description"]))
        rid = _e(_anchor("rec-" + c.path.name))
        head = f"Run record: {_e(name)}" + (f" <small>({_e(c.summary)})</small>" if c.summary else "")
        if c.collapsed:
            parts = [f'<details class="card" id="{rid}"><summary><b>{head}</b></summary>']
        else:
            parts = [f'<div class="card" id="{rid}"><h4>{head}</h4>']
        parts.append(self.facts(Facts([(k, v) for k, v in facts if v is not None])))
        if m.get("scaling"):
            parts.append(f'<div class="note">scaling: {_e(fmt(m["scaling"]))}</div>')
        figs = m.get("figures")
        if not isinstance(figs, dict):
            figs = {}
        keys = [k for k in (c.figure_keys or figs.keys()) if k in figs]
        pairs = [[_label(k), figs[k]] for k in keys if not isinstance(figs[k], (dict, list))]
        per_row = 3 if len(pairs) > 8 else 1  # long tables in three column pairs
        n_rows = -(-len(pairs) // per_row)
        rows = [
            [v for j in range(per_row) for v in (pairs[i + j * n_rows] if i + j * n_rows < len(pairs) else ["", ""])]
            for i in range(n_rows)
        ]
        parts.append(self.table(Table(["figure", "value"] * per_row, rows, title="")))
        stages = m.get("stages") if isinstance(m.get("stages"), list) else []
        if stages:
            srows = []
            for s in stages:
                if not isinstance(s, dict):
                    continue
                extra = {
                    k: v
                    for k, v in s.items()
                    if k not in ("stage", "kind", "steps", "t_end_s") and not isinstance(v, (dict, list))
                }
                srows.append([s.get("stage"), s.get("kind"), s.get("steps"), s.get("t_end_s"), fmt(extra)])
            parts.append(self.table(Table(["stage", "kind", "steps", "t end [s]", "figures"], srows)))
        pngs = sorted((c.path / "figures").glob("*.png")) if (c.path / "figures").is_dir() else []
        if pngs:
            parts.append(
                self.gallery(Gallery([(p, c.captions.get(p.name, _caption_from_name(p))) for p in pngs], max_width=720))
            )
        links = [
            self.link(c.path, "record folder"),
        ]
        for fname in ("manifest.json", "summary.json", "scenario.json"):
            if (c.path / fname).is_file():
                links.append(self.link(c.path / fname))
        series = sorted((c.path / "series").glob("*")) if (c.path / "series").is_dir() else []
        links += [self.link(s, f"series/{s.name}") for s in series if s.is_file()]
        if (c.path / "frames" / "particles.pvd").is_file():
            links.append(self.link(c.path / "frames" / "particles.pvd", "ParaView frames"))
        parts.append(f'<p class="intro">Files: {" · ".join(links)}</p>' + ("</details>" if c.collapsed else "</div>"))
        return "".join(parts)

    # the page --------------------------------------------------------------------------------------------
    def render(self) -> str:
        p = self.page
        body: list[str] = []
        if p.headlines:
            cells = "".join(
                f'<div class="headline"><div class="v">{_e(h.value)}</div><div class="l">{_e(h.label)}'
                f"</div>{f'<div class=d>{_e(h.detail)}</div>' if h.detail else ''}</div>"
                for h in p.headlines
            )
            body.append(f'<section id="headlines"><div class="headlines">{cells}</div></section>')
        if p.sections:
            body.append(
                "<nav>"
                + "".join(f'<a href="#{_e(s.id)}">{_e(s.title)}</a>' for s in p.sections)
                + '<a href="#about">About this run</a></nav>'
            )
        for s in p.sections:
            secs = f" <small>({s.seconds:.1f} s)</small>" if s.seconds is not None else ""
            where = f" <small>{self.link(s.path, self.display(s.path) + '/')}</small>" if s.path else ""
            parts = [f'<section id="{_e(s.id)}"><h2>{_e(s.title)}{secs}{where}</h2>']
            if s.intro:
                parts.append(f'<p class="intro">{_e(s.intro)}</p>')
            parts += [self.block(b) for b in s.blocks]
            parts.append("</section>")
            body.append("".join(parts))
        about = ['<section id="about"><h2>About this run</h2>', self.facts(Facts(p.facts))]
        if p.timings:
            about.append(self.table(Table(["stage", "wall time [s]"], [[k, v] for k, v in p.timings], title="Timings")))
        about += [self.block(b) for b in p.appendix]
        about.append("</section>")
        body.append("".join(about))
        if p.notes:
            body.append(
                '<section id="notes"><h2>Notes</h2>'
                + "".join(f'<div class="note">{_e(n)}</div>' for n in p.notes)
                + "</section>"
            )
        made = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
        sub = f"{final_path(p.root.resolve())} · report written {made}"  # not the staging folder it is written in
        return (
            '<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            '<meta name="viewport" content="width=device-width, initial-scale=1">'
            '<link rel="icon" href="data:,">'
            f"<title>{_e(p.title)}</title><style>{_CSS}</style></head><body>"
            f'<header><h1>{_e(p.title)}</h1><div class="sub">{_e(sub)}</div></header>'
            f"<main>{''.join(body)}"
            f"<footer>Self-contained page written by <code>pavedem report</code>: {self.images} embedded "
            f"figures ({self.image_bytes / 1e6:.1f} MB); links point to files next to it.</footer>"
            "</main></body></html>\n"
        )


def _anchor(text: str) -> str:
    return "".join(ch if ch.isalnum() or ch in "-_" else "-" for ch in text)


def _caption_from_name(path: Path) -> str:
    return path.stem.replace("_", " ")


def render(page: Page) -> tuple[str, int]:
    """The page's HTML and the number of embedded images."""
    r = _Renderer(page)
    text = r.render()
    return text, r.images


def rows_of(items: Iterable[tuple[str, Any]]) -> list[list[Any]]:
    """``[(key, value)]`` -> table rows with readable keys."""
    return [[_label(k), v] for k, v in items]
