"""Plan drawings with matplotlib: floor, static occluders, camera mounts with their FOV wedges, and
the visibility regions (paper 4.3) shaded by how many cameras see them. Reused by later figures.

    fig = plan_figure(room, cameras, visibility)        # a Figure, no pyplot state
    draw_plan(ax, room, cameras, visibility)            # or draw into your own axes
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import shapely
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, PathPatch, Rectangle
from matplotlib.path import Path as MplPath

from occplan.model.camera import Cameras
from occplan.model.room import Room
from occplan.model.visibility import VisibilityMap, build_visibility

# Coverage classes: seen by 0 cameras (blind), 1 (bearing only), 2 (triangulated), 3+.
COVERAGE_COLORS = ("#f4cccc", "#cfe2f3", "#9fc5e8", "#6fa8dc", "#3d85c6", "#1c5a99")
OCCLUDER_COLOR = "#5f6368"
CAMERA_COLOR = "#e69138"
MOUNT_COLOR = "#9e9e9e"


def draw_plan(
    ax: Axes,
    room: Room,
    cameras: Cameras | None = None,
    visibility: VisibilityMap | None = None,
    show_regions: bool = True,
    *,
    max_count_class: int = 5,
    show_mounts: bool = True,
    show_labels: bool = True,
    show_legend: bool = True,
    show_scale_bar: bool = True,
    wedge_rays: bool | None = None,
    title: str | None = None,
) -> Axes:
    """Draw the room's plan into `ax`.

    Regions are shaded by the number of cameras that see them, in classes 0, 1, ...,
    `max_count_class`+: pass the `visibility` map of `cameras` when you have it (it is built here
    when only `cameras` is given). Selected cameras are drawn with an FOV fan and (`wedge_rays`,
    default: up to 8 cameras) dotted FOV rays to the walls; the room's other mounts as grey circles.
    """
    if visibility is None and cameras is not None and show_regions:
        visibility = build_visibility(room, cameras)
    if cameras is None and visibility is not None:
        cameras = visibility.cameras
    size = _size(room)
    legend: list = []

    ax.add_patch(_patch(room.outline, facecolor="white", edgecolor="none", zorder=0))
    if show_regions and visibility is not None:
        legend += _draw_regions(ax, visibility, max_count_class)
    for occ in room.static_occluders:
        ax.add_patch(
            _patch(
                shapely.intersection(occ.polygon, room.outline),
                facecolor=OCCLUDER_COLOR,
                edgecolor="#202124",
                linewidth=0.6,
                zorder=3,
            )
        )
    if room.static_occluders:
        legend.append(Patch(facecolor=OCCLUDER_COLOR, edgecolor="#202124", label="static occluder"))
    ax.add_patch(_patch(room.outline, facecolor="none", edgecolor="black", linewidth=1.6, zorder=4))

    selected = set(cameras.ids) if cameras is not None else set()
    if show_mounts:
        others = [m for m in room.mounts if m.id not in selected]
        if others:
            xy = np.array([m.position for m in others])
            ax.scatter(*xy.T, s=18, facecolor="white", edgecolor=MOUNT_COLOR, lw=1, zorder=6)
            legend.append(
                Line2D(
                    [],
                    [],
                    ls="none",
                    marker="o",
                    mfc="white",
                    mec=MOUNT_COLOR,
                    label="unused mount",
                )
            )
    if cameras is not None and len(cameras):
        rays = len(cameras) <= 8 if wedge_rays is None else wedge_rays
        _draw_cameras(ax, room, cameras, size, rays, show_labels)
        legend.append(
            Line2D(
                [], [], ls="none", marker="o", mfc=CAMERA_COLOR, mec="black", label="camera + FOV"
            )
        )

    minx, miny, maxx, maxy = room.outline.bounds
    pad = 0.06 * size
    ax.set_xlim(minx - pad, maxx + pad)
    ax.set_ylim(miny - pad - (0.05 * size if show_scale_bar else 0.0), maxy + pad)
    ax.set_aspect("equal")
    ax.set_axis_off()
    if show_scale_bar:
        _scale_bar(ax, room, size)
    if show_legend and legend:
        ax.legend(
            handles=legend,
            loc="upper left",
            bbox_to_anchor=(1.01, 1.0),
            frameon=False,
            fontsize=8,
            title="free floor coverage" if show_regions and visibility is not None else None,
            title_fontsize=8,
            alignment="left",
            borderaxespad=0.0,
        )
    ax.set_title(room.name if title is None else title, fontsize=10)
    return ax


def plan_figure(
    room: Room,
    cameras: Cameras | None = None,
    visibility: VisibilityMap | None = None,
    *,
    width_in: float = 8.0,
    **kwargs,
) -> Figure:
    """A Figure holding one `draw_plan`, sized to the room's aspect ratio (legend on the right)."""
    minx, miny, maxx, maxy = room.outline.bounds
    aspect = (maxy - miny + 0.2 * _size(room)) / max(maxx - minx + 0.12 * _size(room), 1e-300)
    plan_w = width_in * 0.72
    fig = Figure(figsize=(width_in, min(max(plan_w * aspect + 0.6, 3.0), 12.0)), dpi=150)
    ax = fig.add_axes((0.02, 0.03, 0.70, 0.90))
    draw_plan(ax, room, cameras, visibility, **kwargs)
    return fig


def coverage_label(count: int, max_count_class: int) -> str:
    if count >= max_count_class:
        return f"seen by {max_count_class}+"
    return f"seen by {count}"


# ---------------------------------------------------------------------------------------------


def _size(room: Room) -> float:
    minx, miny, maxx, maxy = room.outline.bounds
    return max(math.hypot(maxx - minx, maxy - miny), 1e-300)


def _draw_regions(ax: Axes, vis: VisibilityMap, max_count_class: int) -> list:
    classes = min(max_count_class, len(COVERAGE_COLORS) - 1)
    area = np.zeros(classes + 1)
    for r in vis.regions:
        k = min(len(r.cameras), classes)
        area[k] += r.area
        ax.add_patch(
            _patch(
                r.polygon,
                facecolor=COVERAGE_COLORS[k],
                edgecolor=(1.0, 1.0, 1.0, 0.7),
                linewidth=0.35,
                zorder=1,
                gid=f"region-{r.id}",
            )
        )
    total = max(area.sum(), 1e-300)
    shown = max(int(np.flatnonzero(area > 0).max(initial=0)), 1)
    return [
        Patch(
            facecolor=COVERAGE_COLORS[k],
            edgecolor="#bbbbbb",
            label=f"{coverage_label(k, classes)} ({_percent(area[k] / total)})",
        )
        for k in range(shown + 1)
    ]


def _draw_cameras(
    ax: Axes, room: Room, cams: Cameras, size: float, rays: bool, labels: bool
) -> None:
    fan = 0.045 * size
    far = 3.0 * size
    for i, cid in enumerate(cams.ids):
        c = cams.positions[i]
        psi, hf = float(cams.headings[i]), float(cams.half_fov[i])
        ang = np.linspace(psi - hf, psi + hf, 24)
        arc = c + fan * np.column_stack([np.cos(ang), np.sin(ang)])
        wedge = shapely.intersection(shapely.Polygon(np.vstack([c, arc])), room.outline)
        ax.add_patch(
            _patch(
                wedge,
                facecolor=CAMERA_COLOR,
                edgecolor="#783f04",
                alpha=0.75,
                linewidth=0.6,
                zorder=7,
            )
        )
        if rays:
            rng = float(cams.max_range[i]) if np.isfinite(cams.max_range[i]) else far
            for a in (psi - hf, psi + hf):
                ray = shapely.LineString([c, c + rng * np.array([math.cos(a), math.sin(a)])])
                seg = shapely.intersection(ray, room.outline)
                for part in shapely.get_parts(seg):
                    if isinstance(part, shapely.LineString) and part.length > 0:
                        xy = np.asarray(part.coords)
                        ax.plot(*xy.T, ls=":", lw=0.7, color="#783f04", alpha=0.8, zorder=5)
                        break
        ax.scatter(*c, s=22, color=CAMERA_COLOR, edgecolor="black", lw=0.7, zorder=8)
        if labels:  # behind the camera: outside the wall for wall mounts
            p = c - 0.035 * size * np.array([math.cos(psi), math.sin(psi)])
            ax.annotate(
                cid,
                p,
                fontsize=7,
                ha="center",
                va="center",
                zorder=9,
                annotation_clip=False,
            )


def _scale_bar(ax: Axes, room: Room, size: float) -> None:
    minx, miny, maxx, _ = room.outline.bounds
    length = _nice(0.2 * (maxx - minx))
    x0, y0 = minx, miny - 0.07 * size
    h = 0.008 * size
    half = length / 2
    ax.add_patch(Rectangle((x0, y0), half, h, facecolor="black", edgecolor="black", lw=0.6))
    ax.add_patch(Rectangle((x0 + half, y0), half, h, facecolor="white", edgecolor="black", lw=0.6))
    unit = room.units if room.units != "unit" else ("unit" if length == 1 else "units")
    ax.annotate("0", (x0, y0 + 2.2 * h), fontsize=7, ha="center", va="bottom")
    ax.annotate(
        f"{length:g} {unit}", (x0 + length, y0 + 2.2 * h), fontsize=7, ha="center", va="bottom"
    )


def _percent(share: float) -> str:
    pct = 100.0 * share
    if pct == 0 or pct >= 1:
        return f"{pct:.0f}%"
    return f"{pct:.1f}%" if pct >= 0.1 else "<0.1%"


def _nice(x: float) -> float:
    """The largest 1, 2 or 5 x 10^k not above x."""
    k = math.floor(math.log10(x))
    for m in (5, 2, 1):
        if m * 10**k <= x:
            return float(m * 10**k)
    return float(10**k)


def _patch(geom: shapely.Geometry, **kwargs) -> PathPatch:
    """A matplotlib patch for a (multi)polygon, holes included."""
    geom = shapely.orient_polygons(geom, exterior_cw=False)
    verts: list[np.ndarray] = []
    codes: list[np.ndarray] = []
    for poly in shapely.get_parts(geom):
        if poly.is_empty or not isinstance(poly, shapely.Polygon):
            continue
        for ring in (poly.exterior, *poly.interiors):
            xy = np.asarray(ring.coords)
            c = np.full(len(xy), MplPath.LINETO, dtype=np.uint8)
            c[0], c[-1] = MplPath.MOVETO, MplPath.CLOSEPOLY
            verts.append(xy)
            codes.append(c)
    if not verts:
        return PathPatch(MplPath(np.zeros((1, 2))), **kwargs)
    return PathPatch(MplPath(np.vstack(verts), np.concatenate(codes)), **kwargs)


def mount_ids(cameras: Cameras, index: Sequence[int]) -> tuple[str, ...]:
    """Camera indices (as in `Region.cameras`) to mount ids."""
    return tuple(cameras.ids[i] for i in index)
