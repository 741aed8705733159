"""Plan drawings with matplotlib: floor, static occluders, camera mounts with their FOV wedges, and
the visibility regions (paper 4.3) shaded by how many cameras see them. Reused by later figures.

With mounting heights (2.5-D rooms, docs/geometry.md) two more layers: each camera's near blind
zone (the disk below it its vertical FOV misses, radius from `sightline.vertical_limits`) and the
bounded shadows of the static occluders with a top (what they cut from each camera's visible
polygon). A 2-D room draws exactly as before.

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
from occplan.model.sightline import bounded_shadow, occluder_spans, vertical_limits
from occplan.model.visibility import RANGE_QUAD_SEGS, VisibilityMap, build_visibility

# Coverage classes: seen by 0 cameras (blind), 1 (bearing only), 2 (triangulated), 3+.
COVERAGE_COLORS = ("#f4cccc", "#cfe2f3", "#9fc5e8", "#6fa8dc", "#3d85c6", "#1c5a99")
OCCLUDER_COLOR = "#5f6368"
CAMERA_COLOR = "#e69138"
MOUNT_COLOR = "#9e9e9e"
BLIND_COLOR = "#a61c00"  # near blind zone under a camera looking down (2.5-D)
SHADOW_COLOR = "#38761d"  # bounded shadows of occluders with a top (2.5-D)
BLIND_LABEL = "blind zone below camera"
SHADOW_LABEL = "shadow of a low occluder"
MAX_SHADOW_CAMERAS = 8  # more cameras: their shadows drawn as one union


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
    legend += draw_walls(ax, room)
    if cameras is not None and len(cameras) and cameras.has_height:
        legend += _draw_heights(ax, room, cameras, visibility)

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


def draw_walls(ax: Axes, room: Room) -> list:
    """The static occluders (clipped to the floor) and the room outline over everything below
    them; returns the occluders' legend entry (none without occluders)."""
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
    ax.add_patch(_patch(room.outline, facecolor="none", edgecolor="black", linewidth=1.6, zorder=4))
    if not room.static_occluders:
        return []
    return [Patch(facecolor=OCCLUDER_COLOR, edgecolor="#202124", label="static occluder")]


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


def trace_figure(room: Room, cameras: Cameras | None) -> tuple[Figure, Axes]:
    """A figure for a path drawn over the plan (the simulate and track commands): the plan
    without coverage shading, sized to the room; finish it with `trace_legend` and save it with
    `save_trace_figure`."""
    fig = Figure(figsize=(7.0, 5.6), dpi=150, layout="constrained")
    ax = fig.add_subplot()
    draw_plan(ax, room, cameras, show_regions=False, show_legend=True)
    return fig, ax


def trace_legend(ax: Axes, cameras: Cameras | None) -> None:
    """One legend beside the plan: the lines drawn over it (labelled artists) first, then every
    style of the plan itself (static occluder, unused mounts, cameras, their dotted FOV edges)."""
    handles, labels = ax.get_legend_handles_labels()
    plan = ax.get_legend()
    if plan is not None:
        handles += list(plan.legend_handles)
        labels += [t.get_text() for t in plan.texts]
        plan.remove()
    if cameras is not None and 0 < len(cameras) <= 8:  # draw_plan's default: rays up to 8
        handles.append(Line2D([], [], ls=":", lw=0.9, color="#783f04"))
        labels.append("field-of-view edge")
    ax.legend(
        handles, labels, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False, fontsize=8
    )


def save_trace_figure(fig: Figure, path) -> None:
    """Saved without the empty margin around the plan and its legend."""
    fig.savefig(path, dpi=150, bbox_inches="tight", pad_inches=0.08)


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


def blind_zones(room: Room, cameras: Cameras) -> list[shapely.Geometry]:
    """Per camera, the free floor in its near blind zone: the disk of radius `near` from
    `sightline.vertical_limits` (where the depression angle of the target's visible point leaves
    tilt +- vfov/2), empty when near is 0; the whole free floor for a camera that sees no floor."""
    near, far = vertical_limits(cameras, room.visible_height)
    free = room.free_floor
    out = []
    for i in range(len(cameras)):
        r = float(near[i])
        if not float(far[i]) >= r or not np.isfinite(r):
            out.append(free)
        elif r > 0.0:
            disk = shapely.Point(*cameras.positions[i]).buffer(r, quad_segs=RANGE_QUAD_SEGS)
            out.append(shapely.intersection(disk, free))
        else:
            out.append(shapely.Polygon())
    return out


def low_occluder_shadows(
    room: Room, cameras: Cameras, visibility: VisibilityMap
) -> list[shapely.Geometry]:
    """Per camera, the free floor hidden from it by the static occluders with a top: their bounded
    shadows (`sightline.bounded_shadow` over `sightline.occluder_spans`, as the visibility map
    cuts them) inside the camera's FOV wedge, range and vertical limits, minus what the camera's
    visible polygon still holds. Empty polygons when no occluder has a top."""
    finite = [o for o in room.static_occluders if o.height is not None]
    n = len(cameras)
    if not finite:
        return [shapely.Polygon()] * n
    free = room.free_floor
    size = _size(room)
    grid = 10.0 ** round(math.log10(1e-11 * size))
    tops = np.array([o.height for o in finite], dtype=float)
    lo, hi = occluder_spans(cameras, tops, room.visible_height)
    near, far = vertical_limits(cameras, room.visible_height)
    out = []
    for i in range(n):
        c = cameras.positions[i]
        parts = [
            bounded_shadow(c, o.polygon, lo[i, k], hi[i, k], 2.0 * size, grid)
            for k, o in enumerate(finite)
            if lo[i, k] < hi[i, k]
        ]
        if not parts or not float(far[i]) >= float(near[i]):
            out.append(shapely.Polygon())
            continue
        view = shapely.intersection(
            _wedge(c, cameras, i, size, min(float(cameras.max_range[i]), float(far[i]))), free
        )
        if near[i] > 0.0:
            view = shapely.difference(
                view, shapely.Point(*c).buffer(float(near[i]), quad_segs=RANGE_QUAD_SEGS)
            )
        hidden = shapely.difference(
            shapely.intersection(view, shapely.union_all(parts)), visibility.visible_polygons[i]
        )
        out.append(_polygonal(hidden, 1e-9 * size * size))
    return out


def _wedge(c: np.ndarray, cams: Cameras, i: int, size: float, reach: float) -> shapely.Geometry:
    """Camera i's horizontal FOV wedge out to `reach` (past the room when infinite)."""
    r = reach if np.isfinite(reach) else 3.0 * size
    psi, hf = float(cams.headings[i]), float(cams.half_fov[i])
    ang = np.linspace(psi - hf, psi + hf, 2 + int(math.ceil(2 * hf / (math.pi / 64))))
    return shapely.Polygon(np.vstack([c, c + r * np.column_stack([np.cos(ang), np.sin(ang)])]))


def _polygonal(geom: shapely.Geometry, min_area: float) -> shapely.Geometry:
    polys = [
        p for p in shapely.get_parts(geom) if isinstance(p, shapely.Polygon) and p.area > min_area
    ]
    return shapely.MultiPolygon(polys) if polys else shapely.Polygon()


def _draw_heights(ax: Axes, room: Room, cams: Cameras, vis: VisibilityMap | None) -> list:
    """The 2.5-D layers: near blind zones (dashed outline, hatched) and bounded shadows of low
    occluders (hatched), with their legend entries when anything is drawn."""
    legend: list = []
    blind = [b for b in blind_zones(room, cams) if not b.is_empty]
    for b in blind:
        ax.add_patch(
            _patch(
                b,
                facecolor="none",
                edgecolor=BLIND_COLOR,
                hatch="xxxx",
                linewidth=0.8,
                linestyle="--",
                alpha=0.8,
                zorder=7.5,  # over the FOV fan, which covers most of the disk
            )
        )
    if blind:
        legend.append(
            Patch(
                facecolor="white", edgecolor=BLIND_COLOR, hatch="xxxx", ls="--", label=BLIND_LABEL
            )
        )
    if vis is None:
        return legend
    shadows = [s for s in low_occluder_shadows(room, cams, vis) if not s.is_empty]
    if len(shadows) > MAX_SHADOW_CAMERAS:  # one hatch per camera would cover the plan
        shadows = [shapely.union_all(shadows)]
    for s in shadows:
        ax.add_patch(
            _patch(
                s,
                facecolor="none",
                edgecolor=SHADOW_COLOR,
                hatch="////",
                linewidth=0.5,
                alpha=0.6,
                zorder=2,
            )
        )
    if shadows:
        legend.append(
            Patch(facecolor="white", edgecolor=SHADOW_COLOR, hatch="////", label=SHADOW_LABEL)
        )
    return legend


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
