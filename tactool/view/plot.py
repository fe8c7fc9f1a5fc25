"""Static plots drawn in Rerun 2D views: line plots over their own axis, bars by class with error
bars, box plots and heat maps, each with its axes, ticks, axis titles and a legend.

Rerun's time-series and bar-chart views put the selected timeline on the x axis and have no
category names, so the papers' figures whose x axis is not time (Fig. 9 over z, the tap paper's
Fig. 5 over the tap position) or whose bars are classes are drawn here instead, as static
``LineStrips2D``, ``Points2D`` (text) and ``Image`` entities under one root per figure. They read the
same whatever timeline is selected.

A figure's data box is ``WIDTH`` x ``HEIGHT`` view units with the origin at its top left (Rerun's
2D views point y down); :class:`Axes` maps data to it. :func:`view` makes the matching
``Spatial2DView`` with bounds that frame the box, its tick labels and its titles.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt
import rerun as rr
import rerun.blueprint as rrb

WIDTH = 160.0
HEIGHT = 100.0
#: Room around the data box for tick labels, axis titles and the legend (left, top, right, bottom).
MARGIN = (30.0, 24.0, 10.0, 22.0)
LEGEND_WIDTH = 0.0  # the legend is a row above the box

AXIS = [60, 60, 60]
GRID = [225, 225, 225]
TEXT = [40, 40, 40]

# Viridis at five stops: dark blue = 0, yellow = the largest value.
_VIRIDIS = np.array([[68, 1, 84], [59, 82, 139], [33, 145, 140], [94, 201, 98], [253, 231, 37]], dtype=np.float64)


def viridis(u: np.ndarray) -> np.ndarray:
    """RGB uint8 of ``u`` in [0, 1] (clipped); shape u.shape + (3,)."""
    u = np.clip(np.asarray(u, dtype=np.float64), 0.0, 1.0) * (len(_VIRIDIS) - 1)
    lo = np.minimum(u.astype(int), len(_VIRIDIS) - 2)
    frac = (u - lo)[..., None]
    rgb: npt.NDArray[np.uint8] = np.round(_VIRIDIS[lo] * (1 - frac) + _VIRIDIS[lo + 1] * frac).astype(np.uint8)
    return rgb


def nice_ticks(lo: float, hi: float, n: int = 5) -> list[float]:
    """About ``n`` round tick values covering [lo, hi]."""
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        return [lo]
    raw = (hi - lo) / max(n - 1, 1)
    mag = 10 ** math.floor(math.log10(raw))
    step = next(m * mag for m in (1, 2, 5, 10) if m * mag >= raw)
    first = math.ceil(lo / step - 1e-9) * step
    ticks = []
    v = first
    while v <= hi + 1e-9 * step:
        ticks.append(0.0 if abs(v) < step * 1e-9 else v)
        v += step
    return ticks


def fmt(v: float, step: float) -> str:
    decimals = max(0, -math.floor(math.log10(step)) if step > 0 else 0)
    return f"{v:.{decimals}f}"


def robust_range(
    values: Sequence[np.ndarray] | np.ndarray, lo_pct: float = 1.0, hi_pct: float = 99.0, pad: float = 0.08
) -> tuple[float, float]:
    """A y range that fits the bulk of the data: percentiles ``lo_pct``..``hi_pct`` of all finite
    values, widened by ``pad`` of the span. Outliers beyond it are clipped when drawn."""
    flat = np.concatenate([np.ravel(np.asarray(v, dtype=np.float64)) for v in values]) if len(values) else np.zeros(0)
    flat = flat[np.isfinite(flat)]
    if not len(flat):
        return 0.0, 1.0
    lo, hi = np.percentile(flat, [lo_pct, hi_pct])
    if hi <= lo:
        lo, hi = lo - 0.5, hi + 0.5
    span = hi - lo
    return float(lo - pad * span), float(hi + pad * span)


@dataclass
class Axes:
    """Data ranges mapped to the figure's box; the root entity under which it is drawn."""

    root: str
    x: tuple[float, float]
    y: tuple[float, float]
    width: float = WIDTH
    height: float = HEIGHT
    legend: bool = False
    colorbar: bool = False

    def px(self, x: np.ndarray | float) -> np.ndarray:
        x0, x1 = self.x
        return (np.asarray(x, dtype=np.float64) - x0) / (x1 - x0) * self.width

    def py(self, y: np.ndarray | float) -> np.ndarray:
        y0, y1 = self.y
        return self.height - (np.clip(np.asarray(y, dtype=np.float64), y0, y1) - y0) / (y1 - y0) * self.height

    def xy(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        return np.column_stack([self.px(x), self.py(y)])


def text(
    rec: rr.RecordingStream, path: str, positions: list[list[float]], labels: list[str], color: list[int] | None = None
) -> None:
    """Text (Rerun draws a point's label centred below it; the points themselves are invisible)."""
    if positions:
        rec.log(
            path,
            rr.Points2D(positions, labels=labels, radii=0.01, colors=[color or TEXT], show_labels=True),
            static=True,
        )


def frame(
    rec: rr.RecordingStream,
    ax: Axes,
    *,
    xlabel: str,
    ylabel: str,
    xticks: Sequence[float] | None = None,
    xticklabels: Sequence[str] | None = None,
    yticks: Sequence[float] | None = None,
    yticklabels: Sequence[str] | None = None,
    title: str | None = None,
) -> None:
    """The box, grid lines at the y ticks, tick labels and axis titles of ``ax``."""
    w, h = ax.width, ax.height
    box: list[list[float]] = [[0, 0], [w, 0], [w, h], [0, h], [0, 0]]
    rec.log(f"{ax.root}/axes/box", rr.LineStrips2D([box], colors=[AXIS], radii=0.25, draw_order=30.0), static=True)
    yt = list(nice_ticks(*ax.y)) if yticks is None else list(yticks)
    ystep = (yt[1] - yt[0]) if len(yt) > 1 else 1.0
    grid = [[[0, float(ax.py(v))], [w, float(ax.py(v))]] for v in yt]
    if grid:
        rec.log(f"{ax.root}/axes/grid", rr.LineStrips2D(grid, colors=[GRID], radii=0.15, draw_order=1.0), static=True)
    names = list(yticklabels) if yticklabels is not None else [fmt(v, ystep) for v in yt]
    text(rec, f"{ax.root}/axes/yticks", [[-7.0, float(ax.py(v)) - 2.6] for v in yt], names)
    if xticks is None:
        xt = nice_ticks(*ax.x, n=max(3, int(ax.width / 25)))  # tick labels about 25 units apart
        xstep = (xt[1] - xt[0]) if len(xt) > 1 else 1.0
        xticklabels = [fmt(v, xstep) for v in xt]
    else:
        xt = list(xticks)
        xticklabels = list(xticklabels) if xticklabels is not None else [f"{v:g}" for v in xt]
    marks = [[[float(ax.px(v)), h], [float(ax.px(v)), h + 1.5]] for v in xt]
    if marks:
        rec.log(f"{ax.root}/axes/xmarks", rr.LineStrips2D(marks, colors=[AXIS], radii=0.25), static=True)
    text(rec, f"{ax.root}/axes/xticks", [[float(ax.px(v)), h + 1.5] for v in xt], list(xticklabels))
    if xlabel:
        text(rec, f"{ax.root}/axes/xlabel", [[w / 2, h + 12.0]], [xlabel])
    text(rec, f"{ax.root}/axes/ylabel", [[-7.0, -9.0]], [ylabel])
    if title:
        text(rec, f"{ax.root}/axes/title", [[0.12 * w, -15.5]], [title])


def legend(rec: rr.RecordingStream, ax: Axes, items: Sequence[tuple[str, list[int]]]) -> None:
    """One entry per class in a row above the box (a colour mark over each name), never over the data."""
    n = len(items)
    left = 0.3 * ax.width
    step = (ax.width - left) / max(n, 1)
    for i, (name, color) in enumerate(items):
        cx = left + (i + 0.5) * step
        rectangles(rec, f"{ax.root}/legend/{i}/mark", [(cx - 4.0, -19.0, cx + 4.0, -16.5)], [color], draw_order=40.0)
        text(rec, f"{ax.root}/legend/{i}/name", [[cx, -15.5]], [name])
    ax.legend = True


def lines(
    rec: rr.RecordingStream,
    ax: Axes,
    path: str,
    strips: Sequence[tuple[np.ndarray, np.ndarray]],
    color: list[int],
    radius: float = 0.3,
) -> None:
    """Curves (x, y) in one colour, clipped to the y range."""
    data = [ax.xy(x, y) for x, y in strips if len(x) > 1]
    if data:
        rec.log(f"{ax.root}/{path}", rr.LineStrips2D(data, colors=[color], radii=radius, draw_order=10.0), static=True)


def rectangles(
    rec: rr.RecordingStream,
    path: str,
    corners: Sequence[tuple[float, float, float, float]],
    colors: Sequence[list[int]],
    draw_order: float = 10.0,
) -> None:
    """Filled rectangles (x0, y0, x1, y1) in view units: each a one-pixel image, scaled (Rerun's
    2D boxes are outlines only, and thick lines have round ends)."""
    for i, ((x0, y0, x1, y1), color) in enumerate(zip(corners, colors, strict=True)):
        entity = f"{path}/{i}"
        pixels = np.tile(np.array(color[:3], dtype=np.uint8), (2, 2, 1))  # (2, 2, 3)
        rec.log(entity, rr.Image(pixels, color_model="RGB", draw_order=draw_order), static=True)
        rec.log(
            entity,
            rr.Transform3D(
                translation=[min(x0, x1), min(y0, y1), 0.0],
                scale=[max(abs(x1 - x0), 1e-3) / 2, max(abs(y1 - y0), 1e-3) / 2, 1.0],
            ),
            static=True,
        )


def bars(
    rec: rr.RecordingStream,
    ax: Axes,
    path: str,
    x: np.ndarray,
    values: np.ndarray,
    width: float,
    colors: Sequence[list[int]],
    errors: np.ndarray | None = None,
) -> None:
    """Filled bars from 0, optional error bars of +- ``errors``; ``width`` in data units of x."""
    x = np.asarray(x, dtype=np.float64)
    v = np.asarray(values, dtype=np.float64)
    base = float(ax.py(max(ax.y[0], min(0.0, ax.y[1]))))
    half = width / 2 * ax.width / (ax.x[1] - ax.x[0])
    corners, cols = [], []
    for xi, vi, c in zip(x, v, colors, strict=True):
        if np.isfinite(vi):
            cx = float(ax.px(xi))
            corners.append((cx - half, base, cx + half, float(ax.py(vi))))
            cols.append(c)
    rectangles(rec, f"{ax.root}/{path}/bars", corners, cols)
    if errors is not None:
        e = np.asarray(errors, dtype=np.float64)
        whisk = []
        for xi, vi, ei in zip(x, v, e, strict=True):
            if not (np.isfinite(vi) and np.isfinite(ei)):
                continue
            cx = float(ax.px(xi))
            top, bottom = float(ax.py(vi + ei)), float(ax.py(vi - ei))
            cap = half * 0.5
            whisk += [
                [[cx, bottom], [cx, top]],
                [[cx - cap, top], [cx + cap, top]],
                [[cx - cap, bottom], [cx + cap, bottom]],
            ]
        if whisk:
            rec.log(
                f"{ax.root}/{path}/errors",
                rr.LineStrips2D(whisk, colors=[[20, 20, 20]], radii=0.3, draw_order=20.0),
                static=True,
            )


def heatmap(
    rec: rr.RecordingStream,
    root: str,
    values: np.ndarray,
    rows: Sequence[str],
    cols: Sequence[str],
    *,
    xlabel: str,
    ylabel: str,
    cell_text: Sequence[str] | None = None,
) -> Axes:
    """A matrix as coloured cells (viridis from 0 to its largest value), each with its value
    written in it, class names on both axes and a colour bar labelled 0..max."""
    m = np.asarray(values, dtype=np.float64)
    n_rows, n_cols = m.shape
    top = float(np.nanmax(m)) if m.size and np.nanmax(m) > 0 else 1.0
    ax = Axes(root, (0.0, float(n_cols)), (0.0, float(n_rows)), width=HEIGHT * n_cols / max(n_rows, 1), height=HEIGHT)
    cw, ch = ax.width / n_cols, ax.height / n_rows
    rgb = viridis(m / top)  # (rows, cols, 3)
    rec.log(
        f"{root}/cells", rr.Image(rgb, color_model="RGB", magnification_filter="Nearest", draw_order=0.0), static=True
    )
    rec.log(f"{root}/cells", rr.Transform3D(scale=[cw, ch, 1.0]), static=True)
    texts = list(cell_text) if cell_text is not None else [f"{v:g}" for v in m.ravel()]
    text(
        rec,
        f"{root}/counts",
        [[(j + 0.5) * cw, (i + 0.5) * ch - 2.5] for i in range(n_rows) for j in range(n_cols)],
        texts,
    )
    box: list[list[float]] = [[0, 0], [ax.width, 0], [ax.width, ax.height], [0, ax.height], [0, 0]]
    rec.log(f"{root}/axes/box", rr.LineStrips2D([box], colors=[AXIS], radii=0.25, draw_order=30.0), static=True)
    text(rec, f"{root}/axes/cols", [[(j + 0.5) * cw, ax.height + 1.5] for j in range(n_cols)], list(cols))
    text(rec, f"{root}/axes/rows", [[-12.0, (i + 0.5) * ch - 2.5] for i in range(n_rows)], list(rows))
    text(rec, f"{root}/axes/xlabel", [[ax.width / 2, ax.height + 11.0]], [xlabel])
    text(rec, f"{root}/axes/ylabel", [[-12.0, -9.0]], [ylabel])
    # colour bar: 0 at the bottom, the largest value at the top
    bar = viridis(np.linspace(1.0, 0.0, 64))[:, None, :]  # (64, 1, 3)
    x0 = ax.width + 6.0
    rec.log(f"{root}/colorbar", rr.Image(bar, color_model="RGB", draw_order=0.0), static=True)
    rec.log(
        f"{root}/colorbar", rr.Transform3D(translation=[x0, 0.0, 0.0], scale=[5.0, ax.height / 64, 1.0]), static=True
    )
    ticks = [v for v in nice_ticks(0.0, top, n=5) if v < 0.85 * top] + [top]  # 0 .. the largest value
    step = ticks[1] - ticks[0] if len(ticks) > 2 else 1.0
    text(
        rec,
        f"{root}/colorbar_ticks",
        [[x0 + 13.0, ax.height * (1 - v / top) - 2.5] for v in ticks],
        [fmt(v, step) for v in ticks],
    )
    ax.colorbar = True
    return ax


def view(name: str, ax: Axes, *, contents: Sequence[str] | None = None) -> rrb.Spatial2DView:
    """The 2D view that frames ``ax``'s figure: its box, tick labels, titles and legend."""
    left, top, right, bottom = MARGIN
    if ax.colorbar:
        right += 30.0
    return rrb.Spatial2DView(
        name=name,
        contents=list(contents) if contents is not None else [f"{ax.root}/**"],
        visual_bounds=rrb.VisualBounds2D(x_range=[-left, ax.width + right], y_range=[-top, ax.height + bottom]),
        background=[255, 255, 255],
    )
