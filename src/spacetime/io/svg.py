"""A small SVG chart: side-by-side panels of lines, markers, shaded spans, arrows and labels.

What ``plot.svg`` needs and nothing more, written as text (why not matplotlib: docs/decisions/040-plot-svg.md).
Coordinates: each ``Panel`` maps its data limits (``xlim``, ``ylim``: from the data with a 5 % margin
unless set; ``equal`` widens one range so that a metre is as long on both axes) onto its plot area; ticks
are 1-2-5 steps; a line breaks at NaN; everything drawn is clipped to the plot area. Colours ``C0``..``C9``
are the tab10 palette.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence
from html import escape

import numpy as np

PALETTE = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd",
           "#8c564b", "#e377c2", "#7f7f7f", "#bcbd22", "#17becf")
FONT = "font-family='DejaVu Sans, Helvetica, Arial, sans-serif'"


def colour(c: str | int) -> str:
    """A colour: ``"C3"`` or 3 (the palette's), or any SVG colour as given."""
    if isinstance(c, int):
        return PALETTE[c % len(PALETTE)]
    if len(c) == 2 and c[0] == "C" and c[1].isdigit():
        return PALETTE[int(c[1])]
    return c


def nice_ticks(lo: float, hi: float, target: int = 5) -> list[float]:
    """Tick values in [lo, hi] on a 1, 2 or 5 times a power of ten step, about ``target`` of them."""
    span = hi - lo
    if not (math.isfinite(span) and span > 0):
        return [lo]
    raw = span / max(target, 1)
    mag = 10.0 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 5, 10) if m * mag >= raw)
    first = math.ceil(lo / step - 1e-9)
    digits = max(0, 1 - int(math.floor(math.log10(step))))
    ticks = [round((first + k) * step, digits) for k in range(int(math.floor(hi / step + 1e-9)) - first + 1)]
    return [0.0 if abs(v) < 1e-12 * step else v for v in ticks]


def tick_label(v: float) -> str:
    return f"{v:.6g}"


@dataclass
class _Item:
    kind: str          # line, marker, span, arrow, circle, text
    data: dict
    label: str | None = None


@dataclass
class Panel:
    """One chart: a plot area with its items, title, axis labels and a legend below it."""

    title: str = ""
    xlabel: str = ""
    ylabel: str = ""
    xlim: tuple[float, float] | None = None
    ylim: tuple[float, float] | None = None
    equal: bool = False
    items: list[_Item] = field(default_factory=list)

    # -- what a panel holds ------------------------------------------------------------------------------
    def line(self, x: Sequence[float], y: Sequence[float], color: str | int = "C0", width: float = 1.5,
             dashed: bool = False, label: str | None = None) -> None:
        """A polyline through (x, y); NaN in either breaks it."""
        self.items.append(_Item("line", {"x": np.asarray(x, float), "y": np.asarray(y, float),
                                         "color": colour(color), "width": width, "dashed": dashed}, label))

    def markers(self, x: Sequence[float], y: Sequence[float], color: str | int = "C0", size: float = 3.0,
                shape: str = "o", opacity: float = 1.0, label: str | None = None) -> None:
        """Markers at (x, y): ``shape`` "o" (disc) or "s" (square), ``size`` the radius in pixels."""
        self.items.append(_Item("marker", {"x": np.atleast_1d(np.asarray(x, float)),
                                           "y": np.atleast_1d(np.asarray(y, float)), "color": colour(color),
                                           "size": size, "shape": shape, "opacity": opacity}, label))

    def span(self, x0: float, x1: float, color: str | int = "C4", opacity: float = 0.2,
             label: str | None = None) -> None:
        """A shaded band over the whole height between x0 and x1."""
        self.items.append(_Item("span", {"x0": float(x0), "x1": float(x1), "color": colour(color),
                                         "opacity": opacity}, label))

    def arrows(self, x, y, dx, dy, color: str | int = "C1", label: str | None = None) -> None:
        """Arrows from (x, y) to (x + dx, y + dy), in data units."""
        self.items.append(_Item("arrow", {"x": np.asarray(x, float), "y": np.asarray(y, float),
                                          "dx": np.asarray(dx, float), "dy": np.asarray(dy, float),
                                          "color": colour(color)}, label))

    def circle(self, cx: float, cy: float, r: float, color: str | int = "C7", opacity: float = 0.35) -> None:
        """A filled disc of radius r (data units) about (cx, cy)."""
        self.items.append(_Item("circle", {"cx": float(cx), "cy": float(cy), "r": float(r),
                                           "color": colour(color), "opacity": opacity}))

    def text(self, x: float, y: float, s: str, dx: float = 5, dy: float = -5, size: float = 8) -> None:
        """A label at data point (x, y), offset by (dx, dy) pixels."""
        self.items.append(_Item("text", {"x": float(x), "y": float(y), "s": s, "dx": dx, "dy": dy, "size": size}))

    def legend_entries(self) -> list[tuple[str, _Item]]:
        return [(it.label, it) for it in self.items if it.label]

    # -- limits ------------------------------------------------------------------------------------------
    def _data_range(self, axis: str) -> tuple[float, float]:
        vals: list[np.ndarray] = []
        for it in self.items:
            d = it.data
            if it.kind in ("line", "marker"):
                vals.append(d[axis])
            elif it.kind == "arrow":
                vals += [d[axis], d[axis] + d["d" + axis]]
            elif it.kind == "span" and axis == "x":
                vals.append(np.array([d["x0"], d["x1"]]))
        v = np.concatenate([np.ravel(a) for a in vals]) if vals else np.zeros(1)
        v = v[np.isfinite(v)]
        if v.size == 0:
            return 0.0, 1.0
        lo, hi = float(v.min()), float(v.max())
        pad = 0.05 * (hi - lo) if hi > lo else max(abs(lo) * 0.05, 0.5)
        return lo - pad, hi + pad

    def limits(self, width: float, height: float) -> tuple[tuple[float, float], tuple[float, float]]:
        """(xlim, ylim) as drawn on a plot area of width x height pixels."""
        xl = self.xlim or self._data_range("x")
        yl = self.ylim or self._data_range("y")
        if self.equal:
            sx, sy = (xl[1] - xl[0]) / width, (yl[1] - yl[0]) / height
            s = max(sx, sy)
            cx, cy = sum(xl) / 2, sum(yl) / 2
            xl = (cx - s * width / 2, cx + s * width / 2)
            yl = (cy - s * height / 2, cy + s * height / 2)
        return xl, yl


def _f(v: float) -> str:
    return f"{v:.2f}".rstrip("0").rstrip(".")


def _points(px: np.ndarray, py: np.ndarray) -> list[str]:
    """Polyline point lists, one per run of finite points."""
    ok = np.isfinite(px) & np.isfinite(py)
    runs, cur = [], []
    for a, b, good in zip(px, py, ok):
        if good:
            cur.append(f"{_f(a)},{_f(b)}")
        elif cur:
            runs.append(" ".join(cur))
            cur = []
    if cur:
        runs.append(" ".join(cur))
    return runs


class Figure:
    """Panels side by side under one title, as SVG text (``svg``)."""

    PANEL_W, PLOT_H = 520, 330
    LEFT, RIGHT, TOP, BOTTOM = 70, 25, 60, 48
    LEGEND_ROW, LEGEND_COLS = 15, 3

    def __init__(self, panels: Sequence[Panel], title: str = ""):
        self.panels = list(panels)
        self.title = title

    def _legend_layout(self, p: Panel) -> list[tuple[float, int, str, _Item]]:
        """(x offset, row, label, item) of each legend entry: entries flow left to right in columns of a
        third of the panel (an entry too long for one takes as many as it needs) and wrap."""
        w = self.PANEL_W - self.LEFT - self.RIGHT
        col = w / self.LEGEND_COLS
        out, x, row = [], 0.0, 0
        for label, it in p.legend_entries():
            need = 23 + 0.6 * 8 * len(label) + 6  # the key, the text at about 0.6 em per character, a gap
            span = col * math.ceil(need / col)
            if x > 0 and x + span > w + 1e-9:
                x, row = 0.0, row + 1
            out.append((x, row, label, it))
            x += span
        return out

    def _legend_rows(self, p: Panel) -> int:
        layout = self._legend_layout(p)
        return layout[-1][1] + 1 if layout else 0

    def svg(self) -> str:
        rows = max((self._legend_rows(p) for p in self.panels), default=0)
        W = self.PANEL_W * len(self.panels)
        H = self.TOP + self.PLOT_H + self.BOTTOM + rows * self.LEGEND_ROW + 10
        out = [f"<svg xmlns='http://www.w3.org/2000/svg' width='{W}' height='{H}' viewBox='0 0 {W} {H}' {FONT}>",
               f"<rect width='{W}' height='{H}' fill='white'/>",
               f"<text class='suptitle' x='{W / 2:g}' y='22' font-size='14' text-anchor='middle'>"
               f"{escape(self.title)}</text>"]
        for k, p in enumerate(self.panels):
            out += self._panel(p, k, k * self.PANEL_W)
        out.append("</svg>")
        return "\n".join(out) + "\n"

    def _panel(self, p: Panel, k: int, x0: float) -> list[str]:
        left, top = x0 + self.LEFT, self.TOP
        w, h = self.PANEL_W - self.LEFT - self.RIGHT, self.PLOT_H
        (xa, xb), (ya, yb) = p.limits(w, h)
        sx, sy = w / ((xb - xa) or 1.0), h / ((yb - ya) or 1.0)

        def X(v):
            return left + (np.asarray(v, float) - xa) * sx

        def Y(v):
            return top + h - (np.asarray(v, float) - ya) * sy

        clip = f"clip{k}"
        o = [f"<g class='panel' data-title='{escape(p.title)}'>",
             f"<clipPath id='{clip}'><rect x='{_f(left)}' y='{top}' width='{_f(w)}' height='{h}'/></clipPath>",
             f"<text class='title' x='{_f(left + w / 2)}' y='{top - 10}' font-size='12' text-anchor='middle'>"
             f"{escape(p.title)}</text>"]
        for v in nice_ticks(xa, xb):
            px = _f(float(X(v)))
            o.append(f"<line x1='{px}' y1='{top}' x2='{px}' y2='{top + h}' stroke='#e6e6e6'/>"
                     f"<text x='{px}' y='{top + h + 14}' font-size='9' text-anchor='middle'>{tick_label(v)}</text>")
        for v in nice_ticks(ya, yb):
            py = _f(float(Y(v)))
            o.append(f"<line x1='{_f(left)}' y1='{py}' x2='{_f(left + w)}' y2='{py}' stroke='#e6e6e6'/>"
                     f"<text x='{_f(left - 5)}' y='{py}' dy='3' font-size='9' text-anchor='end'>{tick_label(v)}</text>")
        o.append(f"<g clip-path='url(#{clip})'>")
        for it in p.items:
            o += self._item(it, X, Y, top, h, sx, sy)
        o.append("</g>")
        o.append(f"<rect x='{_f(left)}' y='{top}' width='{_f(w)}' height='{h}' fill='none' stroke='black'/>")
        if p.xlabel:
            o.append(f"<text x='{_f(left + w / 2)}' y='{top + h + 30}' font-size='10' text-anchor='middle'>"
                     f"{escape(p.xlabel)}</text>")
        if p.ylabel:
            cy = top + h / 2
            o.append(f"<text x='{_f(left - 48)}' y='{_f(cy)}' font-size='10' text-anchor='middle' "
                     f"transform='rotate(-90 {_f(left - 48)} {_f(cy)})'>{escape(p.ylabel)}</text>")
        o += self._legend(p, left, top + h + self.BOTTOM, w)
        o.append("</g>")
        return o

    @staticmethod
    def _item(it: _Item, X, Y, top: float, h: float, sx: float, sy: float) -> list[str]:
        d = it.data
        if it.kind == "line":
            dash = " stroke-dasharray='5,3'" if d["dashed"] else ""
            return [f"<polyline class='line' fill='none' stroke='{d['color']}' stroke-width='{d['width']:g}'{dash} "
                    f"points='{pts}'/>" for pts in _points(X(d["x"]), Y(d["y"]))]
        if it.kind == "marker":
            r, op = d["size"], d["opacity"]
            shapes = []
            for px, py in zip(X(d["x"]), Y(d["y"])):
                if not (math.isfinite(px) and math.isfinite(py)):
                    continue
                if d["shape"] == "s":
                    shapes.append(f"<rect x='{_f(px - r)}' y='{_f(py - r)}' width='{_f(2 * r)}' height='{_f(2 * r)}' "
                                  f"fill='{d['color']}' fill-opacity='{op:g}'/>")
                else:
                    shapes.append(f"<circle cx='{_f(px)}' cy='{_f(py)}' r='{r:g}' fill='{d['color']}' fill-opacity='{op:g}'/>")
            return shapes
        if it.kind == "span":
            a, b = float(X(d["x0"])), float(X(d["x1"]))
            return [f"<rect class='span' x='{_f(a)}' y='{top}' width='{_f(max(b - a, 0.5))}' height='{h}' "
                    f"fill='{d['color']}' fill-opacity='{d['opacity']:g}'/>"]
        if it.kind == "arrow":
            o = []
            for x, y, dx, dy in zip(X(d["x"]), Y(d["y"]), d["dx"] * sx, -d["dy"] * sy):
                n = math.hypot(dx, dy)
                if not (math.isfinite(n) and n > 0.5):
                    continue
                ux, uy, head = dx / n, dy / n, min(6.0, 0.4 * n)
                ex, ey = x + dx, y + dy
                o.append(f"<line x1='{_f(x)}' y1='{_f(y)}' x2='{_f(ex)}' y2='{_f(ey)}' stroke='{d['color']}' stroke-width='1.3'/>"
                         f"<polygon points='{_f(ex)},{_f(ey)} {_f(ex - head * ux + 0.5 * head * uy)},"
                         f"{_f(ey - head * uy - 0.5 * head * ux)} {_f(ex - head * ux - 0.5 * head * uy)},"
                         f"{_f(ey - head * uy + 0.5 * head * ux)}' fill='{d['color']}'/>")
            return o
        if it.kind == "circle":
            return [f"<ellipse cx='{_f(float(X(d['cx'])))}' cy='{_f(float(Y(d['cy'])))}' rx='{_f(d['r'] * sx)}' "
                    f"ry='{_f(d['r'] * sy)}' fill='{d['color']}' fill-opacity='{d['opacity']:g}'/>"]
        if it.kind == "text":
            return [f"<text x='{_f(float(X(d['x'])) + d['dx'])}' y='{_f(float(Y(d['y'])) + d['dy'])}' "
                    f"font-size='{d['size']:g}'>{escape(d['s'])}</text>"]
        raise ValueError(f"unknown chart item {it.kind!r}")

    def _legend(self, p: Panel, left: float, y0: float, w: float) -> list[str]:
        o = []
        for dx, row, label, it in self._legend_layout(p):
            x, y = left + dx, y0 + row * self.LEGEND_ROW
            c = it.data["color"]
            if it.kind == "span":
                key = f"<rect x='{_f(x)}' y='{_f(y - 8)}' width='18' height='9' fill='{c}' fill-opacity='{it.data['opacity']:g}'/>"
            elif it.kind == "marker":
                key = f"<circle cx='{_f(x + 9)}' cy='{_f(y - 3.5)}' r='3' fill='{c}'/>"
            else:
                dash = " stroke-dasharray='5,3'" if it.data.get("dashed") else ""
                key = f"<line x1='{_f(x)}' y1='{_f(y - 3.5)}' x2='{_f(x + 18)}' y2='{_f(y - 3.5)}' stroke='{c}' stroke-width='2'{dash}/>"
            o.append(f"<g class='legend'>{key}<text x='{_f(x + 23)}' y='{_f(y)}' font-size='8'>{escape(label)}</text></g>")
        return o
