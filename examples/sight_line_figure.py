"""Draw the 2.5-D line of sight of docs/geometry.md: a side view and the plan view of one camera.

    python examples/sight_line_figure.py [OUT.png]          # default: sight_line.png here

A camera 3 m up, tilted 15° (the retail store's), looks across a 2 m gondola at a person 1.75 m tall
whose visible point is at 1.17 m. The side view marks where the vertical field of view starts (the
blind zone), the part of the sight line a person can block (t >= t0) and where the gondola's shadow
ends (a 1 m counter hides nothing: the visible point is above it); the plan view shows the same with the model's own functions (vertical_limits, bounded_shadow).
Every number is computed by occplan.model.sightline, nothing is typed in.
"""

from __future__ import annotations

import sys

import numpy as np
import shapely
from matplotlib.figure import Figure

from occplan.model.camera import Cameras
from occplan.model.room import Mount
from occplan.model.room_schema import CameraModel
from occplan.model.sightline import below_span, bounded_shadow, vertical_limits

H, TILT, VISIBLE, PEOPLE, COUNTER = 3.0, 15.0, 1.17, 1.75, 2.0  # COUNTER: a 2 m gondola
COUNTER_AT = (4.0, 5.0)  # plan distance from the camera, along the sight line


def main(out: str = "sight_line.png") -> None:
    model = CameraModel(fov_deg=70.0, height=H, tilt_deg=TILT)
    cams = Cameras.from_mounts([Mount("c", (0.0, 0.0), 0.0, model)])
    near, far = (float(v[0]) for v in vertical_limits(cams, VISIBLE))
    t0 = float(below_span(cams.heights, PEOPLE, VISIBLE)[0][0])
    c_lo = float(below_span(cams.heights, COUNTER, VISIBLE)[0][0])
    shadow_end = COUNTER_AT[1] / c_lo  # the line clears the gondola's far edge beyond this distance
    x_end = 12.0

    fig = Figure(figsize=(10.0, 4.2), dpi=150)
    side, plan = fig.add_axes((0.06, 0.14, 0.55, 0.76)), fig.add_axes((0.68, 0.14, 0.3, 0.76))

    # side view: camera, the sight line to a person at x, the gondola, the people's height
    x = 10.5  # beyond the shadow: the line clears the gondola
    side.plot(
        [0, x], [H, VISIBLE], color="#1565c0", lw=1.5, label="line of sight to the visible point"
    )
    t = np.linspace(t0, 1.0, 2)
    side.plot(
        t * x,
        H + t * (VISIBLE - H),
        color="#c62828",
        lw=4,
        alpha=0.6,
        label=f"part a person can block (t ≥ t0 = {t0:.2f})",
    )
    side.add_patch(
        _rect(COUNTER_AT[0], 0, COUNTER_AT[1] - COUNTER_AT[0], COUNTER, "#8d6e63", "gondola 2 m")
    )
    side.add_patch(_rect(x - 0.25, 0, 0.5, PEOPLE, "#9e9e9e", "target, 1.75 m"))
    side.axhline(PEOPLE, color="#9e9e9e", ls="dotted", lw=1, label="the people's height")
    side.axvspan(0, near, color="#ef9a9a", alpha=0.4, label=f"blind zone (< {near:.2f} m)")
    side.axvline(
        shadow_end,
        color="#8d6e63",
        ls="dashed",
        lw=1,
        label=f"the gondola's shadow ends ({shadow_end:.2f} m)",
    )
    half = float(np.degrees(cams.half_vfov[0]))
    for a in (TILT - half, TILT + half):  # the vertical field of view's edges
        r = np.radians(a)
        side.plot([0, x_end], [H, H - x_end * np.tan(r)], color="black", lw=0.6, ls="dashdot")
    side.plot([0], [H], marker="v", ms=9, color="black")
    side.set(
        xlim=(0, x_end),
        ylim=(0, 3.6),
        xlabel="plan distance from the camera (m)",
        ylabel="height (m)",
        title=f"side view: camera at 3 m, tilted 15°, vertical FOV {2 * half:.0f}°",
    )
    side.legend(loc="upper right", fontsize=7, frameon=False)

    # plan view: the blind disk and the gondola's bounded shadow, from the model's functions
    counter = shapely.box(COUNTER_AT[0], -1.0, COUNTER_AT[1], 1.0)
    span = below_span(cams.heights, COUNTER, VISIBLE)
    shadow = bounded_shadow(np.zeros(2), counter, float(span[0][0]), float(span[1][0]), x_end, 1e-9)
    shadow = shadow.difference(counter)
    plan.fill(
        *shapely.Point(0, 0).buffer(near).exterior.xy,
        color="#ef9a9a",
        alpha=0.5,
        label="blind zone",
    )
    plan.fill(*counter.exterior.xy, color="#8d6e63", label="gondola")
    for g in getattr(shadow, "geoms", [shadow]):
        plan.fill(*g.exterior.xy, facecolor="none", edgecolor="#5d4037", hatch="///", lw=0.5)
    plan.fill(
        [], [], facecolor="none", edgecolor="#5d4037", hatch="///", label="its bounded shadow"
    )
    plan.plot([0], [0], marker="o", color="black")
    plan.set(xlim=(-1, 10), ylim=(-4, 4), aspect="equal", xlabel="x (m)", title="plan view")
    plan.legend(loc="lower right", fontsize=7, frameon=False)
    fig.savefig(out)
    print(
        f"blind zone {near:.2f} m, people block from t0 = {t0:.3f}, shadow ends {shadow_end:.2f} m"
    )
    print(f"wrote {out}")


def _rect(x, y, w, h, color, label):
    from matplotlib.patches import Rectangle

    return Rectangle((x, y), w, h, color=color, alpha=0.8, label=label)


if __name__ == "__main__":
    main(*sys.argv[1:2])
