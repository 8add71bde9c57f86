"""Small HTML/SVG charts for the control panel (viser's `gui.add_html`): bars, tables and
parallel coordinates (a theta of more than three coordinates)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from html import escape

import numpy as np

from services.dashboard.colors import RGB, css
from services.dashboard.series import unit_scaled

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
    return (f'<div style="max-height:260px;overflow:auto;padding:0 0.75em;{FONT}">'
            f'<table style="border-collapse:collapse;width:100%"><thead><tr>{head}</tr></thead>'
            f'<tbody>{"".join(body)}</tbody></table></div>')  # fmt: skip


# Parallel coordinates ----------------------------------------------------------------------
PC_MARGIN = 30  # left and right of the outer axes: room for their tick labels
PC_AXIS_H = 150
PC_NAME_CHAR = 6.2  # height per character of a vertical axis name at 11px
PC_STAGGER = 6  # more axes than this: tick labels alternate between two rows


@dataclass(frozen=True)
class Line:
    """One polyline of a parallel-coordinates chart: a theta, its colour and tooltip."""

    values: Sequence[float]
    color: RGB
    label: str
    highlighted: bool = False


def axis_xs(count: int, width: float = WIDTH, margin: float = PC_MARGIN) -> np.ndarray:
    """x of each of `count` evenly spaced vertical axes (one axis: the middle)."""
    if count == 1:
        return np.array([width / 2])
    return margin + np.arange(count) * (width - 2 * margin) / (count - 1)


def parallel_coordinates(
    names: Sequence[str],
    lower: Sequence[float],
    upper: Sequence[float],
    lines: Sequence[Line],
    *,
    title: str,
) -> str:
    """One vertical axis per coordinate, from `lower` (bottom) to `upper` (top), labelled with
    its name and bounds; one polyline per line, the highlighted ones drawn last with a halo."""
    count = len(names)
    xs = axis_xs(count)
    stagger = count > PC_STAGGER
    top = 44 if stagger else 34
    bottom = top + PC_AXIS_H
    parts = [f'<text x="0" y="12" style="{FONT};font-weight:bold">{escape(title)}</text>']
    tick = f"{FONT};font-size:9px;fill:#444"
    for k, (x, name, lo, hi) in enumerate(zip(xs, names, lower, upper, strict=True)):
        row = 10 if stagger and k % 2 else 0
        parts.append(f'<line class="axis" x1="{x:.1f}" y1="{top}" x2="{x:.1f}" y2="{bottom}" '
                     'stroke="#888" stroke-width="1"/>')  # fmt: skip
        parts.append(f'<text x="{x:.1f}" y="{top - 6 - (10 if stagger else 0) + row}" '
                     f'text-anchor="middle" style="{tick}">{_fmt(hi)}</text>')  # fmt: skip
        parts.append(f'<text x="{x:.1f}" y="{bottom + 12 + row}" text-anchor="middle" '
                     f'style="{tick}">{_fmt(lo)}</text>')  # fmt: skip
        name_y = bottom + (28 if stagger else 18)
        parts.append(f'<text class="axis-name" x="{x + 4:.1f}" y="{name_y}" text-anchor="end" '
                     f'transform="rotate(-90 {x + 4:.1f} {name_y})" style="{FONT}">'
                     f"{escape(name)}</text>")  # fmt: skip
    scaled = unit_scaled([line.values for line in lines], lower, upper)
    order = sorted(range(len(lines)), key=lambda i: lines[i].highlighted)
    for i in order:
        line = lines[i]
        ys = top + (1.0 - scaled[i]) * PC_AXIS_H
        points = [f"{x:.1f},{y:.1f}" for x, y in zip(xs, ys, strict=True)]
        if len(points) == 1:  # one axis: a dot (a zero-length stroke with round caps)
            points *= 2
        points = " ".join(points)
        tip = f"<title>{escape(line.label)}</title>"
        if line.highlighted:
            parts.append(f'<polyline class="halo" points="{points}" fill="none" '
                         'stroke="#111" stroke-width="5" stroke-linejoin="round" '
                         'stroke-linecap="round"/>')  # fmt: skip
        width, opacity = ("3", "1") if line.highlighted else ("1.5", "0.6")
        selected = " selected" if line.highlighted else ""
        parts.append(f'<polyline class="evaluation{selected}" points="{points}" fill="none" '
                     f'stroke="{css(line.color)}" stroke-width="{width}" '
                     f'stroke-opacity="{opacity}" stroke-linejoin="round" '
                     f'stroke-linecap="round">{tip}</polyline>')  # fmt: skip
    longest = max((len(n) for n in names), default=0)
    height = bottom + (28 if stagger else 18) + PC_NAME_CHAR * longest + 6
    return (f'<div style="padding:0 0.75em"><svg class="parallel-coordinates" '
            f'viewBox="0 0 {WIDTH} {height:.0f}" width="100%" role="img" '
            f'aria-label="{escape(title)}">{"".join(parts)}</svg></div>')  # fmt: skip
