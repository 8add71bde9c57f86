"""Small HTML/SVG charts for the control panel (viser's `gui.add_html`): bars and tables."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from html import escape

from services.dashboard.colors import RGB, css

WIDTH = 360
LABEL_W = 118
VALUE_W = 52
BAR_H = 12
ROW_H = 16
GROUP_H = 16
FONT = "font-family:sans-serif;font-size:11px"


@dataclass(frozen=True)
class Bar:
    label: str
    value: float | None
    color: RGB
    error: float | None = None  # half-width of a whisker (a standard deviation)


def _fmt(value: float | None) -> str:
    if value is None:
        return "–"
    return f"{value:.3g}"


def bar_chart(
    groups: Sequence[tuple[str, Sequence[Bar]]],
    *,
    title: str,
    reference: float | None = None,
    reference_label: str = "",
) -> str:
    """Horizontal bars in labelled groups (a group with an empty label has no title row),
    with an optional dashed reference line (e.g. the original's 1.0)."""
    bars = [b for _, group in groups for b in group]
    top = max([b.value + (b.error or 0.0) for b in bars if b.value is not None]
              + [reference or 0.0, 1e-9])  # fmt: skip
    scale = (WIDTH - LABEL_W - VALUE_W) / (top * 1.05)
    parts, y = [], 18
    parts.append(f'<text x="0" y="12" style="{FONT};font-weight:bold">{escape(title)}</text>')
    for name, group in groups:
        if name:
            y += GROUP_H
            parts.append(f'<text x="0" y="{y - 4}" style="{FONT};font-weight:bold">'
                         f"{escape(name)}</text>")  # fmt: skip
        for bar in group:
            parts.append(_bar(bar, y, scale))
            y += ROW_H
    if reference is not None:
        x = LABEL_W + reference * scale
        parts.append(f'<line x1="{x:.1f}" y1="18" x2="{x:.1f}" y2="{y}" stroke="#444" '
                     'stroke-dasharray="4 3" stroke-width="1"/>')  # fmt: skip
        if reference_label:
            parts.append(f'<text x="{x + 3:.1f}" y="{y + 11}" style="{FONT};fill:#444">'
                         f"{escape(reference_label)}</text>")  # fmt: skip
        y += 14
    return (f'<div style="padding:0 0.75em"><svg viewBox="0 0 {WIDTH} {y + 4}" width="100%" '
            f'role="img" aria-label="{escape(title)}">{"".join(parts)}</svg></div>')  # fmt: skip


def _bar(bar: Bar, y: int, scale: float) -> str:
    out = [f'<text x="{LABEL_W - 4}" y="{y + BAR_H - 2}" text-anchor="end" style="{FONT}">'
           f"{escape(bar.label)}</text>"]  # fmt: skip
    end = LABEL_W
    if bar.value is not None:
        width = max(bar.value * scale, 1.0)
        end = LABEL_W + width
        out.append(f'<rect x="{LABEL_W}" y="{y}" width="{width:.1f}" height="{BAR_H}" '
                   f'fill="{css(bar.color)}"/>')  # fmt: skip
        if bar.error:
            lo = LABEL_W + max(bar.value - bar.error, 0.0) * scale
            hi = LABEL_W + (bar.value + bar.error) * scale
            mid = y + BAR_H / 2
            out.append(f'<line x1="{lo:.1f}" y1="{mid}" x2="{hi:.1f}" y2="{mid}" stroke="#222"/>')
            end = max(end, hi)
    out.append(f'<text x="{end + 4:.1f}" y="{y + BAR_H - 2}" style="{FONT}">'
               f"{_fmt(bar.value)}</text>")  # fmt: skip
    return "".join(out)


def table(
    header: Sequence[str], rows: Sequence[Sequence[str]], highlight: dict[int, str] | None = None
) -> str:
    """A compact HTML table; `highlight` maps row numbers to a CSS background colour."""
    highlight = highlight or {}
    cell = "padding:1px 6px;text-align:right;white-space:nowrap"
    head = "".join(f'<th style="{cell}">{escape(h)}</th>' for h in header)
    body = []
    for k, row in enumerate(rows):
        style = f' style="background:{highlight[k]}"' if k in highlight else ""
        cells = "".join(f'<td style="{cell}">{escape(v)}</td>' for v in row)
        body.append(f"<tr{style}>{cells}</tr>")
    return (f'<div style="max-height:260px;overflow-y:auto;padding:0 0.75em;{FONT}">'
            f'<table style="border-collapse:collapse;width:100%"><thead><tr>{head}</tr></thead>'
            f'<tbody>{"".join(body)}</tbody></table></div>')  # fmt: skip
