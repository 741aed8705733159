"""The pixel-density map (issue 15): over the free floor, the best pixel density (px/m at the
person) any chosen camera reaches there, walls and heights included, drawn in the discrete DORI
bands of `occplan.model.requirements` (IEC 62676-4, the edition `DORI_EDITION`).

The densities come from `occplan.model.coverage` (`coverage_map(room, cameras).density_map()`);
this module only draws them: `draw_density(ax, room, points, density, spacing)` takes any grid of
cell centres and their densities, `density_figure(room, cameras)` asks the coverage map for them.
"""

from __future__ import annotations

import math

import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import BoundaryNorm, ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from occplan.model.camera import Cameras
from occplan.model.requirements import DORI_EDITION, DORI_PX_PER_M
from occplan.model.room import Room
from occplan.output.plot import CAMERA_COLOR, OCCLUDER_COLOR, _patch, _percent

__all__ = ["BAND_COLOURS", "density_bands", "density_figure", "draw_density"]

#: Below detect, then detect, observe, recognise, identify (light to dark: more detail).
BAND_COLOURS = ("#eeeeee", "#fde0a0", "#f6a04d", "#d7301f", "#7f0000")


def density_bands(density: np.ndarray) -> np.ndarray:
    """The band of each density: 0 below detect, 1 detect, ..., 4 identify (edges inclusive)."""
    edges = np.array(sorted(DORI_PX_PER_M.values()))
    return np.searchsorted(edges, np.asarray(density, dtype=float), side="right")


def _band_names() -> list[str]:
    words = sorted(DORI_PX_PER_M, key=DORI_PX_PER_M.__getitem__)
    v = [DORI_PX_PER_M[w] for w in words]
    names = [f"below {words[0]} (< {v[0]:g} px/m)"]
    for i, w in enumerate(words):
        names.append(f"{w} ({v[i]:g}" + (f"-{v[i + 1]:g} px/m)" if i + 1 < len(v) else "+ px/m)"))
    return names


def draw_density(
    ax: Axes,
    room: Room,
    points: np.ndarray,
    density: np.ndarray,
    spacing: float,
    cameras: Cameras | None = None,
) -> list:
    """Paint each grid cell (centre `points`, side `spacing`) in its DORI band; the room outline,
    occluders and cameras over it. Returns the legend handles (each band with its floor share)."""
    pts = np.asarray(points, dtype=float)
    band = density_bands(density)
    x0, y0 = pts.min(axis=0) - spacing / 2
    ix = np.rint((pts[:, 0] - x0 - spacing / 2) / spacing).astype(int)
    iy = np.rint((pts[:, 1] - y0 - spacing / 2) / spacing).astype(int)
    img = np.full((iy.max() + 1, ix.max() + 1), np.nan)
    img[iy, ix] = band
    cmap = ListedColormap(BAND_COLOURS)
    norm = BoundaryNorm(np.arange(-0.5, len(BAND_COLOURS)), cmap.N)
    extent = (x0, x0 + img.shape[1] * spacing, y0, y0 + img.shape[0] * spacing)
    ax.imshow(
        img, origin="lower", extent=extent, cmap=cmap, norm=norm, interpolation="nearest", zorder=1
    )
    for occ in room.static_occluders:
        ax.add_patch(_patch(occ.polygon, facecolor=OCCLUDER_COLOR, edgecolor="#202124", zorder=3))
    ax.add_patch(_patch(room.outline, facecolor="none", edgecolor="black", linewidth=1.6, zorder=4))
    if cameras is not None and len(cameras):
        ax.scatter(
            cameras.positions[:, 0],
            cameras.positions[:, 1],
            s=24,
            color=CAMERA_COLOR,
            edgecolor="black",
            zorder=8,
        )
        for cid, p in zip(cameras.ids, cameras.positions, strict=True):
            ax.annotate(cid, p, xytext=(3, 3), textcoords="offset points", fontsize=6, zorder=9)
    minx, miny, maxx, maxy = room.outline.bounds
    pad = 0.03 * math.hypot(maxx - minx, maxy - miny)
    ax.set_xlim(minx - pad, maxx + pad)
    ax.set_ylim(miny - pad, maxy + pad)
    ax.set_aspect("equal")
    ax.set_axis_off()
    n = max(len(band), 1)
    return [
        Patch(
            facecolor=c,
            edgecolor="#999999",
            label=f"{name}: {_percent(float(np.count_nonzero(band == k)) / n)}",
        )
        for k, (c, name) in enumerate(zip(BAND_COLOURS, _band_names(), strict=True))
    ]


def density_figure(room: Room, cameras: Cameras, width_in: float = 7.5) -> Figure | None:
    """The pixel-density map of `cameras` (None when this build has no `occplan.model.coverage`)."""
    try:
        from occplan.model.coverage import coverage_map
    except ImportError:
        return None
    cov = coverage_map(room, cameras)
    pts = np.asarray(cov.grid.points)
    spacing = getattr(cov.grid, "spacing", None) or _spacing_of(pts)
    minx, miny, maxx, maxy = room.outline.bounds
    plan_w = width_in * 0.62
    fig = Figure(figsize=(width_in, max(plan_w * (maxy - miny) / (maxx - minx) + 0.7, 2.5)))
    ax = fig.add_axes((0.01, 0.02, 0.62, 0.88))
    handles = draw_density(ax, room, pts, cov.density_map(), float(spacing), cameras)
    fig.legend(
        handles=handles,
        loc="upper left",
        bbox_to_anchor=(0.65, 0.9),
        frameon=False,
        fontsize=7,
        title=f"DORI band at the person\n({DORI_EDITION}; share of floor)",
        title_fontsize=7,
        alignment="left",
    )
    fig.suptitle(f"Pixel density of the chosen cameras, {room.name}", fontsize=9, x=0.01, ha="left")
    return fig


def _spacing_of(points: np.ndarray) -> float:
    xs = np.unique(np.round(points[:, 0], 9))
    return float(np.min(np.diff(xs))) if len(xs) > 1 else 1.0
