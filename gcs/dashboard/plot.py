"""Live plots: a rolling history of station samples and a small braille trace plot widget.

``TelemetryHistory`` keeps the last ``window_s`` seconds (station clock) of position error (cm,
NED) and disturbance-force estimate (N, NED). ``render_traces`` draws several series on one
fixed time axis (the right edge is "now", the left edge is now − window) with a symmetric y
range around zero, using braille dots (2 × 4 per character cell). ``TracePlot`` is the Textual
widget; its ``traces`` reactive is replaced (never mutated) on every refresh.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

from rich.console import Console, ConsoleOptions, RenderResult
from rich.segment import Segment
from rich.text import Text
from textual.reactive import reactive
from textual.widget import Widget

from gcs.snapshot import StationSnapshot

from .format import position_error_ned

# Braille dot bits for (column 0..1, row 0..3) inside one character cell.
_BRAILLE_BITS = ((0x01, 0x02, 0x04, 0x40), (0x08, 0x10, 0x20, 0x80))
_BRAILLE_BASE = 0x2800
AXIS_LABEL_WIDTH = 7


@dataclass(frozen=True)
class Trace:
    """One series: times (station clock, s), values (plot units), a rich colour name."""
    label: str
    times: tuple[float, ...]
    values: tuple[float, ...]
    color: str


@dataclass(frozen=True)
class PlotData:
    """Everything one plot needs: traces, the right edge time, window length, y unit."""
    traces: tuple[Trace, ...]
    t_end: float
    window_s: float
    unit: str
    min_range: float = 1.0            # the y half-range never shrinks below this (plot units)
    max_gap_s: float = 2.0            # samples further apart than this are not joined (data gap)


class TelemetryHistory:
    """The last ``window_s`` seconds of position error (cm) and disturbance estimate (N)."""

    def __init__(self, window_s: float = 30.0, max_samples: int = 2000) -> None:
        self.window_s = float(window_s)
        self._samples: deque[tuple[float, tuple[float, float, float] | None,
                                   tuple[float, float, float] | None]] = deque(maxlen=max_samples)

    def __len__(self) -> int:
        return len(self._samples)

    def add(self, snapshot: StationSnapshot) -> bool:
        """Record one snapshot; repeated or older station times are ignored. Returns True if added."""
        t = float(snapshot.t)
        if self._samples and t <= self._samples[-1][0]:
            return False
        err = position_error_ned(snapshot.motion)
        err_cm = None if err is None else tuple(100.0 * c for c in err)
        fd = snapshot.controller.disturbance_force_ned_N
        fd_n = None if fd is None else tuple(float(c) for c in fd)
        self._samples.append((t, err_cm, fd_n))  # type: ignore[arg-type]
        while self._samples and self._samples[0][0] < t - self.window_s:
            self._samples.popleft()
        return True

    @property
    def t_end(self) -> float:
        return self._samples[-1][0] if self._samples else 0.0

    def _traces(self, index: int, labels: Sequence[str], colors: Sequence[str]) -> tuple[Trace, ...]:
        rows = [(s[0], s[index]) for s in self._samples if s[index] is not None]
        times = tuple(r[0] for r in rows)
        return tuple(Trace(labels[k], times, tuple(float(r[1][k]) for r in rows), colors[k])
                     for k in range(3))

    def error_plot(self) -> PlotData:
        """Position error (cm) per NED axis."""
        return PlotData(self._traces(1, ("N", "E", "D"), ("red", "green", "dodger_blue1")),
                        self.t_end, self.window_s, "cm", min_range=5.0)

    def disturbance_plot(self) -> PlotData:
        """Disturbance-force estimate F̂_d (N) per NED axis."""
        return PlotData(self._traces(2, ("N", "E", "D"), ("red", "green", "dodger_blue1")),
                        self.t_end, self.window_s, "N", min_range=0.5)


def nice_range(peak: float, minimum: float) -> float:
    """A round y half-range ≥ peak (1, 2, 5 × 10^k), never below ``minimum``."""
    peak = max(abs(peak), minimum, 1e-9)
    exponent = math.floor(math.log10(peak))
    for mantissa in (1.0, 2.0, 5.0, 10.0):
        candidate = mantissa * 10.0 ** exponent
        if candidate >= peak * (1 - 1e-9):
            return candidate
    return 10.0 ** (exponent + 1)


def fmt_axis(value: float) -> str:
    text = f"{value:+.3g}"
    return text[:AXIS_LABEL_WIDTH - 1].rjust(AXIS_LABEL_WIDTH - 1)


def render_traces(data: PlotData, width: int, height: int) -> list[Text]:
    """Draw ``data`` into ``height`` lines of ``width`` cells (including the y-axis labels)."""
    plot_w = max(1, width - AXIS_LABEL_WIDTH)
    height = max(1, height)
    px_w, px_h = plot_w * 2, height * 4
    peak = max((abs(v) for tr in data.traces for v in tr.values if math.isfinite(v)), default=0.0)
    half = nice_range(peak, data.min_range)
    t0 = data.t_end - data.window_s

    bits = [[0] * plot_w for _ in range(height)]
    owner: list[list[str | None]] = [[None] * plot_w for _ in range(height)]

    def to_px_y(v: float) -> int:
        frac = (half - max(-half, min(half, v))) / (2 * half)   # 0 at top, 1 at bottom
        return min(px_h - 1, int(frac * px_h))

    def plot_dot(x: int, y: int, color: str) -> None:
        cx, cy = x // 2, y // 4
        bits[cy][cx] |= _BRAILLE_BITS[x % 2][y % 4]
        owner[cy][cx] = color

    def to_px_x(t: float) -> int:
        if data.window_s <= 0:
            return px_w - 1
        return max(0, min(px_w - 1, int((t - t0) / data.window_s * px_w)))

    for tr in data.traces:
        prev: tuple[float, int, int] | None = None     # (t, x, y) of the previous sample drawn
        for t, v in zip(tr.times, tr.values):
            if t < t0 or not math.isfinite(v):
                prev = None
                continue
            x, y = to_px_x(t), to_px_y(v)
            if prev is None or t - prev[0] > data.max_gap_s:
                plot_dot(x, y, tr.color)                 # first sample, or after a gap in the data
            else:
                _, x0, y0 = prev                         # a line from the previous sample
                y_last = y0
                for xx in range(x0, x + 1):
                    frac = 1.0 if x == x0 else (xx - x0) / (x - x0)
                    yy = int(round(y0 + frac * (y - y0)))
                    lo, hi = sorted((y_last, yy))        # vertical run keeps steep lines joined
                    for y_run in range(lo, hi + 1):
                        plot_dot(xx, y_run, tr.color)
                    y_last = yy
            prev = (t, x, y)

    zero_row = to_px_y(0.0) // 4
    lines = []
    for row in range(height):
        line = Text()
        if row == 0:
            line.append(fmt_axis(half) + " ", style="dim")
        elif row == height - 1:
            line.append(fmt_axis(-half) + " ", style="dim")
        elif row == zero_row:
            line.append(f"{'0':>{AXIS_LABEL_WIDTH - 1}} ", style="dim")
        else:
            line.append(" " * AXIS_LABEL_WIDTH)
        blank, blank_style = ("┈", "grey42") if row == zero_row else (" ", "")
        run: list[str] = []
        run_style = ""
        for col in range(plot_w):               # one append per run of equal style (cheap)
            cell_bits = bits[row][col]
            if cell_bits:
                ch, style = chr(_BRAILLE_BASE + cell_bits), owner[row][col] or ""
            else:
                ch, style = blank, blank_style
            if style != run_style and run:
                line.append("".join(run), style=run_style)
                run = []
            run_style = style
            run.append(ch)
        if run:
            line.append("".join(run), style=run_style)
        lines.append(line)
    return lines


class _TraceRenderable:
    def __init__(self, data: PlotData | None, width: int, height: int) -> None:
        self.data, self.width, self.height = data, width, height

    def __rich_console__(self, console: Console, options: ConsoleOptions) -> RenderResult:
        if self.data is None or not any(tr.values for tr in self.data.traces):
            yield Text("no data yet", style="dim")
            return
        lines = render_traces(self.data, self.width, self.height)
        for i, line in enumerate(lines):
            yield from line.render(console)
            if i < len(lines) - 1:
                yield Segment.line()


class TracePlot(Widget):
    """A small multi-series plot over a fixed time window; assign ``traces`` to redraw."""

    DEFAULT_CSS = """
    TracePlot { height: 1fr; min-height: 3; }
    """

    data: reactive[PlotData | None] = reactive(None, layout=False)

    def render(self) -> _TraceRenderable:
        return _TraceRenderable(self.data, self.size.width, self.size.height)


def legend_text(title: str, data: PlotData | None) -> Text:
    """Title line with each series' colour and its latest value."""
    t = Text()
    t.append(title, style="bold")
    if data is None:
        return t
    for tr in data.traces:
        latest = tr.values[-1] if tr.values else None
        t.append("  ■ ", style=tr.color)
        t.append(f"{tr.label} ")
        t.append("—" if latest is None else f"{latest:+.2f}")
    t.append(f" {data.unit}   last {data.window_s:.0f} s", style="dim")
    return t

