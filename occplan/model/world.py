"""The simulated world of section 5: the object and M people walking by random waypoints, and every
camera's measurement z_i = f h(x)/d(x) + v_i (eq. 1, σ_v_i(x) of eq. 2) or NaN, with the cause of each
NaN kept.

A `WorldTrace` is a pure function of (room, camera set, crowd size, steps, seed). Randomness comes
from `occplan.seeding.streams(seed)`: the object's motion from "object", the people's from "crowd",
measurement noise and detection from "camera_noise" (one child stream per camera, keyed by the mount
id). Motion never looks at the cameras, so changing the camera set changes neither the trajectories
(common random numbers) nor the noise of the cameras that stay.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import IntEnum
from pathlib import Path

import numpy as np

from occplan.compiled import numba
from occplan.errors import InputError, ParameterError
from occplan.model.camera import Cameras, in_field_of_view, measurement_std, project
from occplan.model.motion import FreeSpace, walk
from occplan.model.room import Room
from occplan.model.scene import CameraChoice, Scene, resolve_cameras
from occplan.model.sightline import in_vertical_fov, people_block_span
from occplan.model.visibility import VisibilityMap, build_visibility
from occplan.seeding import camera_streams, streams

__all__ = [
    "Motion",
    "NaNCause",
    "WorldTrace",
    "measure",
    "resolve_cameras",
    "simulate_motion",
    "simulate_world",
]

TRACE_FORMAT = "occplan-trace/1"


class NaNCause(IntEnum):
    """Why camera i reported z_i = NaN at a step (SEEN: it did not)."""

    SEEN = 0
    FOV = 1  # outside the field of view or beyond max_range
    STATIC = 2  # behind a static occluder or a wall
    PEOPLE = 3  # a moving occluder's cylinder crosses the line of sight
    MISSED = 4  # clear view, not detected (p_detect < 1)


_STAT_KEYS = ("seen", "fov", "static", "people", "missed")


@dataclass(frozen=True, eq=False)
class WorldTrace:
    """True positions and measurements of one simulated run (T steps, M people, N cameras)."""

    object_positions: np.ndarray  # (T, 2)
    occluder_positions: np.ndarray  # (T, M, 2)
    measurements: np.ndarray  # (T, N) pixels, NaN when unseen
    causes: np.ndarray  # (T, N) int8 NaNCause
    camera_ids: tuple[str, ...]
    diameter: float
    seed: int
    steps: int
    room_hash: str = ""
    events: dict[str, int] = field(default_factory=dict)  # motion counters (not saved)

    @property
    def seen(self) -> np.ndarray:
        """η of section 3.1: (T, N) bool, camera i sees the object at step t."""
        return self.causes == NaNCause.SEEN

    @property
    def n_occluders(self) -> int:
        return int(self.occluder_positions.shape[1])

    @property
    def n_cameras(self) -> int:
        return len(self.camera_ids)

    def visibility_stats(self) -> dict[str, dict[str, float]]:
        """Per camera id, the share of steps with each outcome: seen, fov, static, people, missed."""
        out: dict[str, dict[str, float]] = {}
        T = max(self.steps, 1)
        for i, cid in enumerate(self.camera_ids):
            counts = np.bincount(self.causes[:, i].astype(np.int64), minlength=len(NaNCause))
            out[cid] = {k: float(counts[c]) / T for k, c in zip(_STAT_KEYS, NaNCause, strict=True)}
        return out

    def unseen_share(self) -> float:
        """Share of steps where no camera sees the object."""
        if self.n_cameras == 0:
            return 1.0
        return float(np.mean(~self.seen.any(axis=1)))

    def save_npz(self, path: str | Path) -> None:
        """Write the trace as a compressed .npz of plain arrays (no pickle) to exactly `path`
        (given a name without `.npz`, numpy would append it; given an open file, it does not)."""
        with Path(path).open("wb") as fh:
            np.savez_compressed(
                fh,
                format=np.array(TRACE_FORMAT),
                object_positions=self.object_positions,
                occluder_positions=self.occluder_positions,
                measurements=self.measurements,
                causes=self.causes,
                camera_ids=np.array(self.camera_ids, dtype=str),
                diameter=np.array(self.diameter),
                seed=np.array(self.seed, dtype=np.int64),
                steps=np.array(self.steps, dtype=np.int64),
                room_hash=np.array(self.room_hash),
            )

    @classmethod
    def load_npz(cls, path: str | Path) -> WorldTrace:
        """Read a trace written by `save_npz` (allow_pickle=False); bad files raise InputError."""
        try:
            with np.load(path, allow_pickle=False) as f:
                if "format" not in f or str(f["format"]) != TRACE_FORMAT:
                    raise InputError(f"{path}: not an occplan trace ({TRACE_FORMAT})")
                return cls(
                    object_positions=f["object_positions"],
                    occluder_positions=f["occluder_positions"],
                    measurements=f["measurements"],
                    causes=f["causes"].astype(np.int8),
                    camera_ids=tuple(str(s) for s in f["camera_ids"]),
                    diameter=float(f["diameter"]),
                    seed=int(f["seed"]),
                    steps=int(f["steps"]),
                    room_hash=str(f["room_hash"]),
                )
        except (OSError, ValueError, KeyError) as exc:
            raise InputError(f"{path}: cannot read trace ({exc})") from None


@dataclass(frozen=True, eq=False)
class Motion:
    """True trajectories only (no cameras): reusable across camera sets."""

    object_positions: np.ndarray  # (T, 2)
    occluder_positions: np.ndarray  # (T, M, 2)
    diameter: float
    seed: int
    events: dict[str, int]


def simulate_motion(
    room: Room, n_occluders: int, steps: int, seed: int, *, scene: Scene | None = None
) -> Motion:
    """The object and `n_occluders` people walking `steps` steps (section 5 rules, see motion.walk).

    People keep their cylinder (diameter D = room.crowd.diameter) inside the free floor and apart from
    each other; the object is a point that keeps out of every cylinder. `scene`: the room's scene,
    whose free spaces are used (and kept); without one they are built here."""
    if n_occluders < 0:
        raise ParameterError("n_occluders", f"must not be negative, got {n_occluders}")
    if steps < 0:
        raise ParameterError("steps", f"must not be negative, got {steps}")
    if scene is not None and not scene.belongs_to(room):
        raise ParameterError("scene", "the scene was built for another room")
    rng = streams(seed)
    D = room.crowd.diameter

    def space(clearance: float) -> FreeSpace:
        return FreeSpace(room, clearance) if scene is None else scene.free_space(clearance)

    obj_space = space(0.0)
    people_space = space(D / 2.0) if n_occluders else obj_space
    A = n_occluders + 1
    space_of = np.ones(A, dtype=np.int64)
    space_of[0] = 0
    radius = np.full(A, D / 2.0)
    radius[0] = 0.0
    speed = np.full(A, room.crowd.speed)
    speed[0] = room.target.speed
    noise = np.full(A, room.crowd.motion_noise)
    noise[0] = room.target.motion_noise
    pos, events = walk(
        (obj_space, people_space),
        space_of,
        radius,
        speed,
        noise,
        steps,
        (rng["object"], rng["crowd"]),
    )
    return Motion(
        object_positions=np.ascontiguousarray(pos[:, 0]),
        occluder_positions=np.ascontiguousarray(pos[:, 1:]),
        diameter=D,
        seed=seed,
        events=events,
    )


@numba.njit(cache=True)
def _people_block(cam, obj, occ, radius, t_lo, t_hi):
    """(T, N) bool: some occluder centre lies closer than `radius` to the part [t_lo, t_hi] of the
    segment camera-object where the line of sight is lower than the people (all of it in 2-D)."""
    T, N, M = obj.shape[0], cam.shape[0], occ.shape[1]
    out = np.zeros((T, N), dtype=np.bool_)
    r2 = radius * radius
    for t in range(T):
        for i in range(N):
            lo, hi = t_lo[i], t_hi[i]
            if not lo < hi:
                continue  # the line of sight passes over every head
            cx, cy = cam[i, 0], cam[i, 1]
            vx, vy = obj[t, 0] - cx, obj[t, 1] - cy
            vv = vx * vx + vy * vy
            for m in range(M):
                wx, wy = occ[t, m, 0] - cx, occ[t, m, 1] - cy
                s = 0.0
                if vv > 0.0:
                    s = min(max((wx * vx + wy * vy) / vv, lo), hi)
                else:
                    s = lo
                dx, dy = wx - s * vx, wy - s * vy
                if dx * dx + dy * dy < r2:
                    out[t, i] = True
                    break
    return out


def camera_noise_streams(seed: int, camera_ids: Sequence[str]) -> list[np.random.Generator]:
    """One generator per camera, children of the "camera_noise" stream keyed by the mount id, so a
    camera's noise does not depend on which other cameras are in the set."""
    return camera_streams(seed, "camera_noise", camera_ids)


def measure(
    room: Room,
    cameras: Cameras,
    object_positions: np.ndarray,
    occluder_positions: np.ndarray,
    diameter: float,
    seed: int,
    visibility: VisibilityMap | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Measurements (T, N) and NaN causes (T, N) int8 for given trajectories (eqs. 1-2).

    Causes in order of precedence: FOV (outside the wedge or range, or, with mounting heights,
    the vertical field of view), STATIC (walls and static occluders, via the visibility map; an
    occluder with a top only below the line of sight), PEOPLE (a cylinder centre closer than D/2
    to the part of the line of sight lower than the people, docs/geometry.md), MISSED (clear
    view, not detected w.p. 1 - p_detect), else SEEN with
    z = f h/d + σ_v(x) w, w ~ N(0, 1)."""
    x = np.ascontiguousarray(object_positions, dtype=np.float64).reshape(-1, 2)
    occ = np.ascontiguousarray(occluder_positions, dtype=np.float64)
    T, N = len(x), len(cameras)
    if visibility is None:
        visibility = build_visibility(room, cameras)
    elif tuple(visibility.cameras.ids) != tuple(cameras.ids):
        raise ParameterError("visibility", "the visibility map was built for other cameras")
    fov = in_field_of_view(cameras, x)
    if cameras.has_height:
        fov &= in_vertical_fov(cameras, x, room.visible_height)
    clear = visibility.sees(x) & fov
    t_lo, t_hi = people_block_span(cameras, room.crowd_height, room.visible_height)
    people = _people_block(
        np.ascontiguousarray(cameras.positions, dtype=np.float64),
        x,
        occ,
        diameter / 2.0,
        np.ascontiguousarray(t_lo, dtype=np.float64),
        np.ascontiguousarray(t_hi, dtype=np.float64),
    )
    causes = np.full((T, N), NaNCause.SEEN, dtype=np.int8)
    causes[~fov] = NaNCause.FOV
    causes[fov & ~clear] = NaNCause.STATIC
    blocked = clear & people
    causes[blocked] = NaNCause.PEOPLE
    gens = camera_noise_streams(seed, cameras.ids)
    w = np.empty((T, N))
    u = np.empty((T, N))
    for i, g in enumerate(gens):
        w[:, i] = g.standard_normal(T)
        u[:, i] = g.random(T)
    missed = clear & ~people & (u >= cameras.p_detect)
    causes[missed] = NaNCause.MISSED
    seen = causes == NaNCause.SEEN
    with np.errstate(invalid="ignore"):
        z = project(cameras, x) + measurement_std(cameras, x) * w
    z[~seen] = np.nan
    return z, causes


def simulate_world(
    room: Room,
    cameras: CameraChoice,
    n_occluders: int,
    steps: int,
    seed: int,
    visibility: VisibilityMap | None = None,
    object_path: np.ndarray | None = None,
    *,
    scene: Scene | None = None,
) -> WorldTrace:
    """One run of the world: `simulate_motion` then `measure` (a pure function of its arguments).

    `object_path` ((steps, 2), optional): a scripted path for the object in place of its random
    waypoints (the paper's experiment, section 6: a predefined path, virtual people walking by
    random waypoints who do not avoid it). `scene`: the (room, cameras) scene whose visibility map
    and free spaces are used; built from `room`, `cameras` and `visibility` when not given."""
    scene = Scene.of(room, cameras, scene=scene, visibility=visibility)
    cams = scene.cameras
    motion = simulate_motion(room, n_occluders, steps, seed, scene=scene)
    object_positions = motion.object_positions
    if object_path is not None:
        object_positions = np.ascontiguousarray(np.asarray(object_path, dtype=float))
        if object_positions.shape != (steps, 2):
            raise ParameterError(
                "object_path",
                f"expected {steps} points (x, y), got shape {object_positions.shape}",
            )
    z, causes = measure(
        room,
        cams,
        object_positions,
        motion.occluder_positions,
        motion.diameter,
        seed,
        scene.visibility,
    )
    return WorldTrace(
        object_positions=object_positions,
        occluder_positions=motion.occluder_positions,
        measurements=z,
        causes=causes,
        camera_ids=tuple(cams.ids),
        diameter=motion.diameter,
        seed=seed,
        steps=steps,
        room_hash=room.content_hash,
        events=motion.events,
    )
