"""The report's plan drawing (issue 15): the chosen cameras over the floor, drawn so that an
installer can read it and, on paper, measure it.

- the free floor shaded by how many chosen cameras see it (the exact visibility regions of paper
  4.3), one colour per count from 0 (blind floor: red, hatched) to the largest count drawn, with a
  discrete colour bar no taller than the plan;
- each camera's field of view clipped by the walls and static occluders (its visible polygon), a
  small fan for its heading, and its id placed where it collides with no other label or camera
  (`place_labels`: candidate offsets tried in order, bounding boxes checked in display space);
- the near blind zone under each camera looking down (2.5-D rooms), the zones of `room.zones`
  outlined and named, a north arrow when `room.north_deg` is given, a scale bar, a legend of every
  style drawn; no axes frame (the room's outline is drawn itself, so an L-shaped notch is not read as
  part of the room).

`plan_drawing(room, cameras, scale=S)` draws at exactly 1:S on paper (the figure's inches are paper
inches: place it at its own size and the scale bar measures true) and returns a `PlanLayout` that
says where the plan and its scale bar sit in the figure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import matplotlib
import numpy as np
import shapely
from matplotlib.axes import Axes
from matplotlib.cm import ScalarMappable
from matplotlib.colors import BoundaryNorm, ListedColormap
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import FancyArrowPatch, Patch, Rectangle
from matplotlib.text import Annotation

from occplan.model.camera import Cameras
from occplan.model.requirements import METRES_PER_UNIT
from occplan.model.room import Room
from occplan.model.visibility import VisibilityMap
from occplan.output.plot import (
    BLIND_COLOR,
    CAMERA_COLOR,
    MOUNT_COLOR,
    _nice,
    _patch,
    _percent,
    blind_zones,
    draw_walls,
)

__all__ = [
    "STANDARD_SCALES",
    "PlanLayout",
    "coverage_colours",
    "place_labels",
    "plan_drawing",
    "printable_scale",
]

#: Drawing scales an engineer reads (1:S); `printable_scale` takes the largest that fits.
STANDARD_SCALES = (20, 25, 50, 100, 200, 250, 500, 1000, 2000, 2500, 5000, 10000)
ZERO_COLOUR = "#f4cccc"  # blind floor (as `occplan show`)
FOV_COLOUR = "#783f04"
ZONE_COLOUR = "#7b1fa2"
MM_PER_IN = 25.4
# Margins of the figure around the plan axes, inches.
_RIGHT_IN = 1.15  # colour bar and north arrow
_TOP_IN = 0.4
_LEFT_IN = 0.15
_LEGEND_ROW_IN = 0.19


@dataclass(frozen=True)
class PlanLayout:
    """Where things sit in a `plan_drawing` figure, in inches from its bottom-left corner.

    scale: S of 1:S on paper (None: sized to `width_in`, not to scale); axes: (x, y, w, h) of the
    plan; bar: (x0, x1, y) of the scale bar's two ends; bar_length: its length in room units;
    max_count: the largest number of cameras that see a point of the floor drawn (the colour bar's
    top); labels: each camera label's box (x0, y0, x1, y1)."""

    width_in: float
    height_in: float
    scale: int | None
    axes: tuple[float, float, float, float]
    bar: tuple[float, float, float]
    bar_length: float
    units: str
    max_count: int
    labels: tuple[tuple[float, float, float, float], ...]

    @property
    def bar_mm(self) -> float:
        """The scale bar's length on paper, millimetres (the figure placed at its own size)."""
        return (self.bar[1] - self.bar[0]) * MM_PER_IN


def _extent(room: Room) -> tuple[float, float, float, float, float]:
    minx, miny, maxx, maxy = room.outline.bounds
    size = max(math.hypot(maxx - minx, maxy - miny), 1e-300)
    pad = 0.03 * size
    bar_space = 0.07 * size  # below the floor: the scale bar
    return minx - pad, miny - pad - bar_space, maxx + pad, maxy + pad, size


def _inches_per_unit(scale: int, units: str) -> float:
    """Paper inches per room unit at 1:scale."""
    return METRES_PER_UNIT.get(units, 1.0) / scale / (MM_PER_IN / 1000.0)


def _legend_rows(n_entries: int, ncols: int) -> int:
    return max(1, math.ceil(n_entries / ncols))


def printable_scale(room: Room, max_width_in: float, max_height_in: float) -> int:
    """The largest standard scale 1:S (smallest S) at which the whole plan figure fits in
    `max_width_in` x `max_height_in` (margins, legend and colour bar included)."""
    x0, y0, x1, y1, _ = _extent(room)
    legend_in = _legend_rows(10, 2) * _LEGEND_ROW_IN + 0.3  # the most entries, two columns
    for s in STANDARD_SCALES:
        k = _inches_per_unit(s, room.units)
        w = (x1 - x0) * k + _LEFT_IN + _RIGHT_IN
        h = (y1 - y0) * k + _TOP_IN + legend_in
        if w <= max_width_in and h <= max_height_in:
            return s
    return STANDARD_SCALES[-1]


def coverage_colours(max_count: int) -> list:
    """One colour per count 0..max_count: 0 light red (blind), then blues getting darker."""
    blues = matplotlib.colormaps["Blues"]
    if max_count <= 0:
        return [ZERO_COLOUR]
    steps = np.linspace(0.25, 0.85, max_count) if max_count > 1 else np.array([0.45])
    return [ZERO_COLOUR] + [blues(float(t)) for t in steps]


def plan_drawing(
    room: Room,
    cameras: Cameras | None,
    visibility: VisibilityMap | None = None,
    *,
    scale: int | None = None,
    width_in: float = 7.5,
    title: str | None = None,
    show_mounts: bool = True,
    dpi: int = 150,
) -> tuple[Figure, PlanLayout]:
    """The plan drawing of `cameras` in `room` (see the module docstring) and its layout.

    scale: draw at exactly 1:scale (the plan's size then follows from the room and its units);
    None: the figure is `width_in` wide."""
    x0, y0, x1, y1, size = _extent(room)
    if scale is not None:
        k = _inches_per_unit(scale, room.units)
    else:
        k = (width_in - _LEFT_IN - _RIGHT_IN) / (x1 - x0)
    ax_w, ax_h = (x1 - x0) * k, (y1 - y0) * k
    if cameras is not None and len(cameras) and visibility is None:
        visibility = VisibilityMap(room, cameras)
    # The legend's entries are known before drawing: count them to size the figure.
    fig_w = ax_w + _LEFT_IN + _RIGHT_IN
    ncols = 3 if fig_w >= 6.0 else 2
    has_cams = cameras is not None and len(cameras) > 0
    n_entries = (
        1  # outline
        + 3 * (visibility is not None)  # blind floor, seen by, field of view
        + bool(room.static_occluders)
        + bool(room.zones)
        + (show_mounts and len(room.mounts) > (len(cameras) if cameras is not None else 0))
        + 2 * has_cams  # camera, heading
        + (has_cams and not room.is_2d)  # blind below a camera
    )
    legend_in = _legend_rows(n_entries, ncols) * _LEGEND_ROW_IN + 0.3
    fig_h = ax_h + _TOP_IN + legend_in
    fig = Figure(figsize=(fig_w, fig_h), dpi=dpi)
    ax = fig.add_axes((_LEFT_IN / fig_w, legend_in / fig_h, ax_w / fig_w, ax_h / fig_h))
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    ax.set_axis_off()
    legend: list = []

    ax.add_patch(_patch(room.outline, facecolor="white", edgecolor="none", zorder=0))
    max_count = 0
    if visibility is not None:
        max_count, handles = _draw_coverage(fig, ax, visibility, ax_w, ax_h)
        legend += handles
    legend += draw_walls(ax, room)
    legend.append(Line2D([], [], color="black", lw=1.6, label="room outline (walls)"))
    obstacles = _draw_zones(ax, room, legend)
    selected = set(cameras.ids) if cameras is not None else set()
    others = [m for m in room.mounts if m.id not in selected]
    if show_mounts and others:
        xy = np.array([m.position for m in others])
        ax.scatter(
            xy[:, 0], xy[:, 1], s=10, facecolor="white", edgecolor=MOUNT_COLOR, lw=0.8, zorder=6
        )
        legend.append(Line2D([], [], ls="none", marker="o", ms=4, mfc="white", mec=MOUNT_COLOR))
        legend[-1].set_label("candidate mount, not used")
    texts: list[Annotation] = []
    if cameras is not None and len(cameras):
        _draw_fov(ax, room, cameras, visibility, size, legend)
        if not room.is_2d:
            _draw_blind_below(ax, room, cameras, legend)
        ax.scatter(
            cameras.positions[:, 0],
            cameras.positions[:, 1],
            s=26,
            color=CAMERA_COLOR,
            edgecolor="black",
            lw=0.7,
            zorder=8,
        )
        legend.append(
            Line2D([], [], ls="none", marker="o", mfc=CAMERA_COLOR, mec="black", label="camera")
        )
        texts = place_labels(fig, ax, cameras, obstacles)
    bar = _scale_bar(ax, room, x0, x1, y0, size, k)
    if room.north_deg is not None:
        _north_arrow(fig, (_LEFT_IN, legend_in, ax_w, ax_h), room.north_deg)
    fig.legend(
        handles=legend,
        loc="lower left",
        bbox_to_anchor=(_LEFT_IN / fig_w, 0.04 / fig_h),
        ncols=ncols,
        frameon=False,
        fontsize=7,
        handlelength=1.6,
        columnspacing=1.2,
    )
    heading = room.name if title is None else title
    if scale is not None:
        heading += f"  (scale 1:{scale} on paper)"
    fig.text(_LEFT_IN / fig_w, 1 - 0.1 / fig_h, heading, fontsize=9, va="top")
    inv = fig.dpi_scale_trans.inverted()
    fig.draw_without_rendering()
    boxes = tuple(tuple(t.get_window_extent().transformed(inv).extents) for t in texts)
    (bx0, by), (bx1, _) = inv.transform(
        ax.transData.transform([(bar[0], bar[2]), (bar[1], bar[2])])
    )
    layout = PlanLayout(
        width_in=fig_w,
        height_in=fig_h,
        scale=scale,
        axes=(_LEFT_IN, legend_in, ax_w, ax_h),
        bar=(float(bx0), float(bx1), float(by)),
        bar_length=bar[1] - bar[0],
        units=room.units,
        max_count=max_count,
        labels=boxes,  # type: ignore[arg-type]
    )
    return fig, layout


def _draw_coverage(
    fig: Figure, ax: Axes, vis: VisibilityMap, ax_w: float, ax_h: float
) -> tuple[int, list]:
    """Shade the regions by camera count; a discrete colour bar 0..max drawn, at most 70% of the
    plan's height. Returns (max count, legend handles)."""
    regions = [r for r in vis.regions if r.area > 0]
    max_count = max((len(r.cameras) for r in regions), default=0)
    colours = coverage_colours(max_count)
    area = np.zeros(max_count + 1)
    for r in regions:
        k = len(r.cameras)
        area[k] += r.area
        ax.add_patch(
            _patch(
                r.polygon,
                facecolor=colours[k],
                edgecolor=(1.0, 1.0, 1.0, 0.6),
                linewidth=0.3,
                hatch="...." if k == 0 else None,
                zorder=1,
            )
        )
    cmap = ListedColormap(colours)
    norm = BoundaryNorm(np.arange(-0.5, max_count + 1.0), cmap.N)
    height = min(0.7, max(0.35, 0.22 * (max_count + 1) / max(ax_h, 1e-9)))
    cax = ax.inset_axes((1.0 + 0.12 / ax_w, 0.0, 0.16 / ax_w, height))
    cb = fig.colorbar(ScalarMappable(norm=norm, cmap=cmap), cax=cax, ticks=range(max_count + 1))
    cb.ax.tick_params(labelsize=7, length=2)
    cb.set_label("cameras that see the floor", fontsize=7)
    total = max(area.sum(), 1e-300)
    handles = [
        Patch(
            facecolor=ZERO_COLOUR,
            edgecolor="#bbbbbb",
            hatch="....",
            label=f"blind floor, seen by no camera ({_percent(area[0] / total)})",
        ),
        Patch(
            facecolor=colours[-1] if max_count else ZERO_COLOUR,
            edgecolor="#bbbbbb",
            label=f"seen by 1 to {max_count} cameras (colour bar)" if max_count else "no camera",
        ),
    ]
    return max_count, handles


def _draw_fov(
    ax: Axes, room: Room, cams: Cameras, vis: VisibilityMap | None, size: float, legend: list
) -> None:
    """Each camera's visible polygon outlined (its FOV clipped by walls and occluders) and a fan."""
    fan = 0.035 * size
    for i in range(len(cams)):
        c = cams.positions[i]
        if vis is not None:
            ax.add_patch(
                _patch(
                    vis.visible_polygons[i],
                    facecolor="none",
                    edgecolor=FOV_COLOUR,
                    linewidth=0.6,
                    linestyle=(0, (3, 2)),
                    alpha=0.7,
                    zorder=5,
                )
            )
        psi, hf = float(cams.headings[i]), float(cams.half_fov[i])
        ang = np.linspace(psi - hf, psi + hf, 24)
        arc = c + fan * np.column_stack([np.cos(ang), np.sin(ang)])
        wedge = shapely.intersection(shapely.Polygon(np.vstack([c, arc])), room.outline)
        ax.add_patch(
            _patch(
                wedge,
                facecolor=CAMERA_COLOR,
                edgecolor=FOV_COLOUR,
                alpha=0.8,
                linewidth=0.5,
                zorder=7,
            )
        )
    if vis is not None:
        legend.append(
            Line2D(
                [], [], color=FOV_COLOUR, lw=0.8, ls=(0, (3, 2)), label="field of view (to walls)"
            )
        )
    legend.append(
        Patch(facecolor=CAMERA_COLOR, edgecolor=FOV_COLOUR, alpha=0.8, label="camera heading")
    )


def _draw_blind_below(ax: Axes, room: Room, cams: Cameras, legend: list) -> None:
    blind = [b for b in blind_zones(room, cams) if not b.is_empty]
    for b in blind:
        ax.add_patch(
            _patch(
                b,
                facecolor="none",
                edgecolor=BLIND_COLOR,
                hatch="xxxx",
                linewidth=0.7,
                linestyle="--",
                alpha=0.8,
                zorder=7.5,
            )
        )
    if blind:
        legend.append(Patch(facecolor="white", edgecolor=BLIND_COLOR, hatch="xxxx", ls="--"))
        legend[-1].set_label("blind below a camera")


def _draw_zones(ax: Axes, room: Room, legend: list) -> list:
    """Outline and name each zone; returns the name texts (obstacles for the camera labels)."""
    texts = []
    for z in room.zones:
        ax.add_patch(
            _patch(
                z.polygon,
                facecolor="none",
                edgecolor=ZONE_COLOUR,
                linewidth=1.2,
                linestyle=(0, (6, 2)),
                zorder=6,
            )
        )
        p = z.polygon.representative_point()
        texts.append(
            ax.annotate(
                z.name,
                (p.x, p.y),
                fontsize=7,
                color=ZONE_COLOUR,
                ha="center",
                va="center",
                style="italic",
                zorder=9,
                bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8},
            )
        )
    if room.zones:
        legend.append(Line2D([], [], color=ZONE_COLOUR, lw=1.2, ls=(0, (6, 2)), label="zone"))
    return texts


def place_labels(fig: Figure, ax: Axes, cams: Cameras, obstacles: list) -> list[Annotation]:
    """Each camera's id at the first of a ring of offsets (behind the camera first, then turning
    away from it, nearer rings first) whose box overlaps no placed label, no camera marker and no
    obstacle and stays inside the figure; a thin leader line when the label sits off its camera."""
    fig.draw_without_rendering()
    fig_box = fig.bbox
    marker_r = 4.0 * fig.dpi / 72.0  # a camera marker's radius, pixels
    centres = ax.transData.transform(cams.positions)
    taken = [(cx - marker_r, cy - marker_r, cx + marker_r, cy + marker_r) for cx, cy in centres]
    taken += [tuple(o.get_window_extent().extents) for o in obstacles]
    # the colour bar (an inset of the plan) with its ticks and label
    taken += [tuple(c.get_tightbbox().extents) for c in ax.child_axes]
    turns = [0, 1, -1, 2, -2, 3, -3, 4]
    out = []
    for i, cid in enumerate(cams.ids):
        behind = float(cams.headings[i]) + math.pi
        placed = None
        for radius in (9.0, 15.0, 24.0, 36.0):
            for t in turns:
                a = behind + t * math.pi / 4
                dx, dy = radius * math.cos(a), radius * math.sin(a)
                ha = "left" if dx > 2 else "right" if dx < -2 else "center"
                va = "bottom" if dy > 2 else "top" if dy < -2 else "center"
                txt = ax.annotate(
                    cid,
                    cams.positions[i],
                    xytext=(dx, dy),
                    textcoords="offset points",
                    fontsize=7,
                    ha=ha,
                    va=va,
                    zorder=9,
                    annotation_clip=False,
                    bbox={"boxstyle": "square,pad=0.1", "fc": "white", "ec": "none", "alpha": 0.75},
                )
                box = txt.get_window_extent().extents
                inside = (
                    box[0] >= fig_box.x0
                    and box[1] >= fig_box.y0
                    and box[2] <= fig_box.x1
                    and box[3] <= fig_box.y1
                )
                if inside and not any(_overlap(box, b) for b in taken):
                    placed = (txt, radius, box)
                    break
                txt.remove()
            if placed:
                break
        if placed is None:  # crowded: the nearest spot behind the camera
            a = behind
            txt = ax.annotate(
                cid,
                cams.positions[i],
                xytext=(9 * math.cos(a), 9 * math.sin(a)),
                textcoords="offset points",
                fontsize=7,
                ha="center",
                va="center",
                zorder=9,
                annotation_clip=False,
            )
            placed = (txt, 9.0, txt.get_window_extent().extents)
        txt, radius, box = placed
        if radius > 9.0:
            ax.annotate(
                "",
                cams.positions[i],
                xytext=((box[0] + box[2]) / 2, (box[1] + box[3]) / 2),
                textcoords="figure pixels",
                zorder=8.5,
                arrowprops={
                    "arrowstyle": "-",
                    "lw": 0.5,
                    "color": "0.3",
                    "shrinkA": 4,
                    "shrinkB": 3,
                },
            )
        taken.append((box[0], box[1], box[2], box[3]))
        out.append(txt)
    return out


def _overlap(a, b) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


def _scale_bar(
    ax: Axes, room: Room, x0: float, x1: float, y0: float, size: float, inches_per_unit: float
) -> tuple[float, float, float]:
    """A black-and-white bar below the floor (the middle tick labelled when there is room);
    returns (start, end, y) in room units."""
    minx = room.outline.bounds[0]
    length = _nice(0.3 * (x1 - x0))
    y = y0 + 0.025 * size
    h = 0.008 * size
    half = length / 2
    ax.add_patch(Rectangle((minx, y), half, h, facecolor="black", edgecolor="black", lw=0.6))
    ax.add_patch(Rectangle((minx + half, y), half, h, facecolor="white", edgecolor="black", lw=0.6))
    unit = room.units if room.units != "unit" else ("unit" if length == 1 else "units")
    ticks = [(minx, "0"), (minx + length, f"{length:g} {unit}")]
    if length * inches_per_unit >= 1.3:
        ticks.insert(1, (minx + half, f"{half:g}"))
    for x, s in ticks:
        ax.annotate(
            s,
            (x, y + h),
            xytext=(0, 2),
            textcoords="offset points",
            fontsize=7,
            ha="center",
            va="bottom",
        )
    return minx, minx + length, y + h / 2


def _north_arrow(fig: Figure, ax_box: tuple[float, float, float, float], north_deg: float) -> None:
    """An arrow pointing north (degrees CCW from +x) in the right margin, above the colour bar."""
    x, y, w, h = ax_box
    cx, cy = x + w + 0.6, y + h - 0.4  # inches
    r = 0.25
    a = math.radians(north_deg)
    dx, dy = r * math.cos(a), r * math.sin(a)
    fig.add_artist(
        FancyArrowPatch(
            (cx - dx, cy - dy),
            (cx + dx, cy + dy),
            transform=fig.dpi_scale_trans,
            arrowstyle="-|>",
            mutation_scale=12,
            lw=1.2,
            color="black",
        )
    )
    fig.text(
        cx + 1.5 * dx,
        cy + 1.5 * dy,
        "N",
        transform=fig.dpi_scale_trans,
        ha="center",
        va="center",
        fontsize=9,
        weight="bold",
    )
