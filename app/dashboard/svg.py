"""Charts drawn as SVG on the server: line charts, bar charts, histograms and bands.

Every plotted element carries its numbers in ``data-*`` attributes (``data-values``,
``data-value``, ``data-counts``, ...), the values as given (SI units, not pixels), so a browser
test can compare what is drawn with the API's JSON. Colours are presentation attributes, not
``style``: the dashboard's Content-Security-Policy allows no inline style.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from datetime import UTC, datetime

from markupsafe import Markup, escape

#: Colour of each verdict (pass, warning, fail, unknown) and of chart elements without one.
VERDICT_COLOURS = {"pass": "#2e7d32", "warning": "#e69500", "fail": "#c62828",
                   "unknown": "#6d6d6d"}
#: Series colours (colour-blind safe, Okabe-Ito).
PALETTE = ("#0072b2", "#d55e00", "#009e73", "#cc79a7", "#e69f00", "#56b4e9", "#000000")
WIDTH, HEIGHT = 760, 300
MARGIN_LEFT, MARGIN_RIGHT, MARGIN_TOP, MARGIN_BOTTOM = 64, 16, 34, 46


def _num(value: float) -> str:
    return f"{value:.2f}"


def _data(values: Sequence[float | None]) -> str:
    """A JSON list of the values (null for a missing one), for a ``data-*`` attribute."""
    return json.dumps([None if v is None or not math.isfinite(v) else v for v in values])


def nice_ticks(low: float, high: float, n: int = 5) -> list[float]:
    """About ``n`` round tick values covering [low, high]."""
    if not high > low:
        high = low + (abs(low) or 1.0)
    raw = (high - low) / max(n, 1)
    magnitude = 10 ** math.floor(math.log10(raw))
    step = next(m * magnitude for m in (1, 2, 2.5, 5, 10) if m * magnitude >= raw)
    first = math.ceil(low / step - 1e-9) * step
    ticks = []
    value = first
    while value <= high + 1e-9 * step:
        ticks.append(0.0 if abs(value) < 1e-12 * step else value)
        value += step
    return ticks


def tick_label(value: float) -> str:
    """Short label of a tick value (engineering notation for small and large numbers)."""
    if value == 0:
        return "0"
    if abs(value) >= 1e5 or abs(value) < 1e-3:
        return f"{value:.3g}"
    return f"{value:.4g}"


def time_label(epoch_s: float, span_s: float) -> str:
    """Tick label of a UTC time: date and hour for spans over two days, else hour:minute."""
    moment = datetime.fromtimestamp(epoch_s, UTC)
    return moment.strftime("%m-%d %H:%M" if span_s > 2 * 86400 else "%H:%M")


@dataclass
class Frame:
    """Data ranges mapped onto the plot area of a ``WIDTH`` x ``HEIGHT`` chart."""

    x_low: float
    x_high: float
    y_low: float
    y_high: float
    width: int = WIDTH
    height: int = HEIGHT

    def __post_init__(self) -> None:
        if not self.x_high > self.x_low:
            self.x_low, self.x_high = self.x_low - 0.5, self.x_low + 0.5
        if not self.y_high > self.y_low:
            pad = abs(self.y_low) * 0.1 or 1.0
            self.y_low, self.y_high = self.y_low - pad, self.y_high + pad

    def x(self, value: float) -> float:
        span = self.width - MARGIN_LEFT - MARGIN_RIGHT
        return MARGIN_LEFT + (value - self.x_low) / (self.x_high - self.x_low) * span

    def y(self, value: float) -> float:
        span = self.height - MARGIN_TOP - MARGIN_BOTTOM
        clipped = min(max(value, self.y_low), self.y_high)
        return self.height - MARGIN_BOTTOM - (clipped - self.y_low) / (
            self.y_high - self.y_low) * span


@dataclass
class Series:
    """One line (or set of points) of a chart; ``None`` values leave a gap."""

    name: str
    xs: list[float]
    ys: list[float | None]
    colour: str
    points: bool = False
    attrs: dict[str, str] = field(default_factory=dict)
    #: Put the xs in ``data-xs`` (off where the chart names its x elsewhere, e.g. by ids).
    with_xs: bool = True


@dataclass
class Band:
    """A shaded interval: between ``lows`` and ``highs`` at ``xs`` (a series' band), or a
    horizontal band from ``low`` to ``high`` over the whole chart when ``xs`` is empty."""

    name: str
    colour: str
    low: float = 0.0
    high: float = 0.0
    xs: list[float] = field(default_factory=list)
    lows: list[float] = field(default_factory=list)
    highs: list[float] = field(default_factory=list)


@dataclass
class HLine:
    """A horizontal reference line (a limit, a threshold, a target)."""

    y: float
    label: str
    colour: str = "#c62828"
    dashed: bool = True
    attrs: dict[str, str] = field(default_factory=dict)


def _attrs(attrs: dict[str, str]) -> str:
    return "".join(f' {escape(k)}="{escape(v)}"' for k, v in attrs.items())


def _open(chart: str, title: str, frame: Frame, attrs: dict[str, str] | None = None
          ) -> list[str]:
    return [f'<svg class="chart" data-chart="{escape(chart)}"{_attrs(attrs or {})} role="img" '
            f'viewBox="0 0 {frame.width} {frame.height}" width="{frame.width}" '
            f'height="{frame.height}" xmlns="http://www.w3.org/2000/svg">',
            f"<title>{escape(title)}</title>"]


def _axes(frame: Frame, x_label: str, y_label: str, x_time: bool,
          x_ticks: list[float] | None = None, x_tick_labels: list[str] | None = None
          ) -> list[str]:
    out = ['<g class="axes" stroke="#999" stroke-width="1" fill="none">',
           f'<line x1="{MARGIN_LEFT}" y1="{frame.height - MARGIN_BOTTOM}" '
           f'x2="{frame.width - MARGIN_RIGHT}" y2="{frame.height - MARGIN_BOTTOM}"/>',
           f'<line x1="{MARGIN_LEFT}" y1="{MARGIN_TOP}" x2="{MARGIN_LEFT}" '
           f'y2="{frame.height - MARGIN_BOTTOM}"/></g><g class="ticks" font-size="11" '
           'fill="#333">']
    for t in nice_ticks(frame.y_low, frame.y_high):
        if frame.y_low - 1e-12 <= t <= frame.y_high + 1e-12:
            y = _num(frame.y(t))
            out.append(f'<line x1="{MARGIN_LEFT - 4}" y1="{y}" x2="{frame.width - MARGIN_RIGHT}"'
                       f' y2="{y}" stroke="#eee"/><text x="{MARGIN_LEFT - 6}" y="{y}" '
                       f'text-anchor="end" dominant-baseline="middle">{tick_label(t)}</text>')
    if x_ticks is None:
        x_ticks = [t for t in nice_ticks(frame.x_low, frame.x_high, 6)
                   if frame.x_low <= t <= frame.x_high]
        span = frame.x_high - frame.x_low
        x_tick_labels = [time_label(t, span) if x_time else tick_label(t) for t in x_ticks]
    for t, label in zip(x_ticks, x_tick_labels or [], strict=True):
        x = _num(frame.x(t))
        out.append(f'<text x="{x}" y="{frame.height - MARGIN_BOTTOM + 15}" '
                   f'text-anchor="middle">{escape(label)}</text>')
    out.append(f'<text x="{(MARGIN_LEFT + frame.width - MARGIN_RIGHT) / 2:.0f}" '
               f'y="{frame.height - 6}" text-anchor="middle">{escape(x_label)}</text>')
    out.append(f'<text x="12" y="{(MARGIN_TOP + frame.height - MARGIN_BOTTOM) / 2:.0f}" '
               f'text-anchor="middle" transform="rotate(-90 12 '
               f'{(MARGIN_TOP + frame.height - MARGIN_BOTTOM) / 2:.0f})">{escape(y_label)}'
               "</text></g>")
    return out


def _hline(frame: Frame, line: HLine) -> str:
    y = _num(frame.y(line.y))
    dash = ' stroke-dasharray="6 4"' if line.dashed else ""
    return (f'<g class="hline"{_attrs({"data-y": repr(line.y), **line.attrs})}>'
            f'<line x1="{MARGIN_LEFT}" y1="{y}" x2="{frame.width - MARGIN_RIGHT}" y2="{y}" '
            f'stroke="{line.colour}" stroke-width="1.5"{dash}/><text '
            f'x="{frame.width - MARGIN_RIGHT - 4}" y="{float(y) - 4:.2f}" text-anchor="end" '
            f'font-size="11" fill="{line.colour}">{escape(line.label)}</text></g>')


def _legend(frame: Frame, items: list[tuple[str, str]]) -> list[str]:
    """Coloured keys above the plot area, wrapped onto a second row when needed."""
    out = ['<g class="legend" font-size="11">']
    x, y = float(MARGIN_LEFT), 4.0
    for name, colour in items:
        width = 22 + 6.2 * len(name)
        if x + width > frame.width - MARGIN_RIGHT and x > MARGIN_LEFT:
            x, y = float(MARGIN_LEFT), y + 14
        out.append(f'<rect x="{x:.1f}" y="{y}" width="10" height="10" '
                   f'fill="{colour}"/><text x="{x + 14:.1f}" y="{y + 9}" '
                   f'fill="#222">{escape(name)}</text>')
        x += width
    out.append("</g>")
    return out


def _path(frame: Frame, xs: Sequence[float], ys: Sequence[float | None]) -> str:
    parts, pen_down = [], False
    for x, y in zip(xs, ys, strict=True):
        if y is None or not math.isfinite(y):
            pen_down = False
            continue
        parts.append(f"{'L' if pen_down else 'M'}{_num(frame.x(x))} {_num(frame.y(y))}")
        pen_down = True
    return " ".join(parts)


def line_chart(chart: str, title: str, series: list[Series], x_label: str, y_label: str,
               hlines: Sequence[HLine] = (), bands: Sequence[Band] = (), x_time: bool = False,
               y_low: float | None = None, y_high: float | None = None,
               attrs: dict[str, str] | None = None) -> Markup:
    """Lines (or points) of ``series`` with reference lines and shaded bands.

    Each series is a ``<g class="series" data-series=name data-xs=... data-values=...>``;
    a time axis takes x in seconds since the epoch (UTC); ``attrs`` go on the ``<svg>``.
    """
    xs = [x for s in series for x in s.xs] + [x for b in bands for x in b.xs]
    ys = [y for s in series for y in s.ys if y is not None and math.isfinite(y)]
    ys += [v for b in bands for v in (*b.lows, *b.highs)] + [h.y for h in hlines]
    ys += [v for b in bands if not b.xs for v in (b.low, b.high)]
    frame = Frame(min(xs, default=0.0), max(xs, default=1.0),
                  y_low if y_low is not None else min(ys, default=0.0),
                  y_high if y_high is not None else max(ys, default=1.0) * 1.05)
    out = _open(chart, title, frame, attrs)
    for band in bands:
        if band.xs:
            top = " ".join(f"{_num(frame.x(x))},{_num(frame.y(h))}"
                           for x, h in zip(band.xs, band.highs, strict=True))
            bottom = " ".join(f"{_num(frame.x(x))},{_num(frame.y(lo))}"
                              for x, lo in reversed(list(zip(band.xs, band.lows, strict=True))))
            out.append(f'<polygon class="band" data-band="{escape(band.name)}" '
                       f'data-lows="{escape(_data(band.lows))}" '
                       f'data-highs="{escape(_data(band.highs))}" points="{top} {bottom}" '
                       f'fill="{band.colour}" fill-opacity="0.18" stroke="none"/>')
        else:
            y1, y0 = frame.y(band.high), frame.y(band.low)
            out.append(f'<rect class="band" data-band="{escape(band.name)}" '
                       f'data-low="{band.low!r}" data-high="{band.high!r}" x="{MARGIN_LEFT}" '
                       f'y="{_num(y1)}" width="{frame.width - MARGIN_LEFT - MARGIN_RIGHT}" '
                       f'height="{_num(y0 - y1)}" fill="{band.colour}" fill-opacity="0.15"/>')
    out += _axes(frame, x_label, y_label, x_time)
    out += [_hline(frame, h) for h in hlines]
    for s in series:
        attrs = {"data-series": s.name, **({"data-xs": _data(s.xs)} if s.with_xs else {}),
                 "data-values": _data(s.ys), **s.attrs}
        out.append(f'<g class="series"{_attrs(attrs)}>')
        if s.points:
            out += [f'<circle cx="{_num(frame.x(x))}" cy="{_num(frame.y(y))}" r="2.5" '
                    f'fill="{s.colour}"/>' for x, y in zip(s.xs, s.ys, strict=True)
                    if y is not None and math.isfinite(y)]
        else:
            out.append(f'<path d="{_path(frame, s.xs, s.ys)}" fill="none" '
                       f'stroke="{s.colour}" stroke-width="1.6"/>')
        out.append("</g>")
    out += _legend(frame, [(s.name, s.colour) for s in series])
    out.append("</svg>")
    return Markup("".join(out))


@dataclass
class Bar:
    """One bar: label under it, value, colour, extra ``data-*`` attributes."""

    label: str
    value: float | None
    colour: str
    attrs: dict[str, str] = field(default_factory=dict)


def bar_chart(chart: str, title: str, bars: list[Bar], y_label: str,
              hlines: Sequence[HLine] = (), bands: Sequence[Band] = (),
              y_low: float = 0.0, y_high: float | None = None,
              groups: Sequence[tuple[int, str]] = (),
              legend: Sequence[tuple[str, str]] = ()) -> Markup:
    """Vertical bars, each ``<rect class="bar" data-label=... data-value=...>``; a missing
    value draws no bar (``data-value="null"``). ``groups`` (bars per group, label) label
    consecutive bars together instead of one by one; ``legend`` names the colours."""
    values = [b.value for b in bars if b.value is not None and math.isfinite(b.value)]
    top = y_high if y_high is not None else max(
        [*values, *(h.y for h in hlines), *(b.high for b in bands)], default=1.0) * 1.1
    frame = Frame(0.0, float(max(len(bars), 1)), min([y_low, *values]), top)
    slot = (frame.width - MARGIN_LEFT - MARGIN_RIGHT) / max(len(bars), 1)
    out = _open(chart, title, frame)
    for band in bands:
        y1, y0 = frame.y(band.high), frame.y(band.low)
        out.append(f'<rect class="band" data-band="{escape(band.name)}" x="{MARGIN_LEFT}" '
                   f'y="{_num(y1)}" width="{frame.width - MARGIN_LEFT - MARGIN_RIGHT}" '
                   f'height="{_num(y0 - y1)}" fill="{band.colour}" fill-opacity="0.15"/>')
    centres = [i + 0.5 for i in range(len(bars))]
    out += _axes(frame, "", y_label, False, centres, ["" for _ in bars])
    for i, bar in enumerate(bars):
        x = MARGIN_LEFT + i * slot + 0.15 * slot
        value = bar.value if bar.value is not None and math.isfinite(bar.value) else None
        attrs = {"data-label": bar.label, "data-value": "null" if value is None else repr(value),
                 **bar.attrs}
        base = frame.y(max(frame.y_low, 0.0))
        y = frame.y(value) if value is not None else base
        out.append(f'<rect class="bar"{_attrs(attrs)} x="{_num(x)}" y="{_num(min(y, base))}" '
                   f'width="{_num(0.7 * slot)}" height="{_num(abs(base - y))}" '
                   f'fill="{bar.colour}"><title>{escape(bar.label)}: '
                   f'{"n/a" if value is None else tick_label(value)}</title></rect>')
        if not groups:
            out.append(_two_lines(MARGIN_LEFT + (i + 0.5) * slot,
                                  frame.height - MARGIN_BOTTOM + 13, short(bar.label)))
    first = 0
    for count, label in groups:
        out.append(_two_lines(MARGIN_LEFT + (first + count / 2) * slot,
                              frame.height - MARGIN_BOTTOM + 13, label))
        first += count
    out += [_hline(frame, h) for h in hlines]
    out += _legend(frame, list(legend))
    out.append("</svg>")
    return Markup("".join(out))


def _two_lines(x: float, y: float, label: str) -> str:
    """A centred tick label, its words split over two lines."""
    words = label.split()
    half = (len(words) + 1) // 2
    lines = [" ".join(words[:half]), " ".join(words[half:])]
    spans = "".join(f'<tspan x="{_num(x)}" dy="{0 if i == 0 else 11}">{escape(line)}</tspan>'
                    for i, line in enumerate(lines) if line)
    return (f'<text x="{_num(x)}" y="{y}" text-anchor="middle" font-size="10" '
            f'fill="#333">{spans}</text>')


def short(name: str) -> str:
    """A criterion's short label: ``max_deck_acceleration_m_s2`` -> ``deck acceleration``."""
    words = name.removeprefix("max_").split("_")
    units = {"m", "s2", "kmh", "pa", "kg"}
    while words and words[-1] in units:
        words.pop()
    return " ".join(words)


def histogram(chart: str, title: str, edges: list[float], counts: list[int], limit: float,
              x_label: str) -> Markup:
    """Histogram bars (``<rect class="bin" data-low data-high data-count>``, the whole set in
    the ``<svg>``'s ``data-edges`` / ``data-counts``) with the limit as a vertical line."""
    frame = Frame(min(edges[0], limit), max(edges[-1], limit), 0.0, max(counts, default=1) * 1.1)
    out = _open(chart, title, frame, {"data-edges": _data(edges),
                                      "data-counts": json.dumps(counts),
                                      "data-limit": repr(limit)})
    out += _axes(frame, x_label, "samples", False)
    for low, high, count in zip(edges[:-1], edges[1:], counts, strict=True):
        x0, x1, y = frame.x(low), frame.x(high), frame.y(count)
        out.append(f'<rect class="bin" data-low="{low!r}" data-high="{high!r}" '
                   f'data-count="{count}" x="{_num(x0)}" y="{_num(y)}" '
                   f'width="{_num(max(x1 - x0 - 0.5, 0.5))}" '
                   f'height="{_num(frame.y(0) - y)}" fill="#0072b2"/>')
    x = _num(frame.x(limit))
    out.append(f'<g class="limit" data-limit="{limit!r}"><line x1="{x}" y1="{MARGIN_TOP}" '
               f'x2="{x}" y2="{frame.height - MARGIN_BOTTOM}" stroke="#c62828" '
               f'stroke-width="2" stroke-dasharray="6 4"/><text x="{float(x) - 4:.2f}" '
               f'y="{MARGIN_TOP + 12}" text-anchor="end" font-size="11" fill="#c62828">limit '
               f"{tick_label(limit)}</text></g>")
    out.append("</svg>")
    return Markup("".join(out))


def interval_chart(chart: str, title: str, xs: list[float], means: list[float],
                   lows: list[float], highs: list[float], labels: list[str], x_label: str,
                   y_label: str) -> Markup:
    """Estimates with error bars (``<g class="estimate" data-x data-mean data-low
    data-high>``), e.g. a parameter estimate against the passage count."""
    frame = Frame(min(xs, default=0.0) - 0.5, max(xs, default=1.0) + 0.5,
                  min(lows, default=0.0) * 0.98, max(highs, default=1.0) * 1.02)
    out = _open(chart, title, frame)
    out += _axes(frame, x_label, y_label, False)
    for x, mean, low, high, label in zip(xs, means, lows, highs, labels, strict=True):
        cx = _num(frame.x(x))
        out.append(f'<g class="estimate" data-x="{x!r}" data-mean="{mean!r}" data-low="{low!r}"'
                   f' data-high="{high!r}" data-label="{escape(label)}"><line x1="{cx}" '
                   f'y1="{_num(frame.y(low))}" x2="{cx}" y2="{_num(frame.y(high))}" '
                   f'stroke="#0072b2" stroke-width="2"/><circle cx="{cx}" '
                   f'cy="{_num(frame.y(mean))}" r="4" fill="#0072b2"/><text x="{cx}" '
                   f'y="{_num(frame.y(high) - 6)}" text-anchor="middle" font-size="11" '
                   f'fill="#333">{escape(label)}</text></g>')
    out.append("</svg>")
    return Markup("".join(out))
