"""The geometric requirements of issue 14, checked before any simulation: the share of free floor
no camera sees (`max_blind_fraction`), K-coverage (`min_coverage`), a zone's `min_cameras` and a
zone's pixel-density reach (the share of the zone seen by a camera at the zone's px/m, which must
be at least `dori_probability`: a necessary condition, people can only lower the share).

All four are static (walls, static occluders, FOV, range, the blind zone below a high camera):
they depend only on which cameras are chosen, so `occplan.model.coverage.coverage_map` of every
candidate is built once, on the grid `occplan regions` uses, and asked about column subsets. The planner uses them in two ways (docs/planner.md):

- a **filter**: a camera set that fails them is not simulated (`meets`), and
- a **repair** after rounding the relaxation (`repair`): 1-swaps that lower the total shortfall
  most, until the set meets them (or no swap helps), and `keep` restricts the information swaps
  to sets that still meet them.

Coverage fractions are not written as constraints of the relaxation: "seen by >= K cameras" at a
grid point is a 0/1 event, which needs an auxiliary variable per point and relaxes to fractional
cameras covering everything (the same looseness as the log-det gap, for small N), whereas the
check on the rounded set is exact.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from occplan.model.coverage import CoverageGrid, CoverageMap, coverage_map
from occplan.model.requirements import Requirements, Zone
from occplan.planning.placement import InformationModel

__all__ = [
    "CoverageGuard",
    "ShortfallTables",
    "candidate_coverage",
    "has_geometric_requirements",
    "keeper",
    "repair",
    "shortfalls",
    "total_shortfall",
]


def has_geometric_requirements(requirements: Requirements, zones: Sequence[Zone]) -> bool:
    """True when the room asks for blind floor, K-coverage, zone cameras or zone pixel density."""
    return (
        requirements.max_blind_fraction is not None
        or requirements.min_coverage is not None
        or any(z.min_cameras is not None or z.px_per_m is not None for z in zones)
    )


def candidate_coverage(
    model: InformationModel, sees: np.ndarray | None = None, grid: CoverageGrid | None = None
) -> CoverageMap:
    """The static coverage of every candidate camera of `model` (columns in `model.mounts` order)
    on the grid `occplan regions` uses (`grid`, default `coverage_grid(room)`), built once;
    `sees`: that grid's static visibility when known."""
    return coverage_map(model.room, list(model.mount_ids), grid, sees=sees)


def _zone_k_fraction(cov: CoverageMap, columns: np.ndarray, zone: Zone, k: int) -> float:
    """Share (by area) of the zone's points seen by at least k of the cameras `columns`; a zone
    smaller than a cell counts its points equally."""
    mask = cov.grid.zone_mask(zone)
    w = cov.grid.weights[mask]
    if not w.sum() > 0.0:
        w = np.ones(len(w))
    return float(w @ (cov.counts(columns)[mask] >= k) / w.sum())


def shortfalls(
    coverage: CoverageMap,
    requirements: Requirements,
    zones: Sequence[Zone],
    columns: Sequence[int] | np.ndarray,
) -> dict[str, float]:
    """By how much the cameras `columns` miss each geometric requirement (shares of floor; only
    the missed ones, so {} means the set meets them all). Keys: "max_blind_fraction",
    "min_coverage", "zone <name>: min_cameras" (the share of the zone seen by fewer), "zone
    <name>: dori" (dori_probability - the share seen at the zone's px/m)."""
    out: dict[str, float] = {}
    r = requirements
    columns = np.asarray(columns, dtype=int)
    if r.max_blind_fraction is not None:
        gap = coverage.blind_fraction(columns) - r.max_blind_fraction
        if gap > 1e-12:
            out["max_blind_fraction"] = gap
    if r.min_coverage is not None:
        gap = r.min_coverage.fraction - coverage.k_fraction(r.min_coverage.cameras, columns)
        if gap > 1e-12:
            out["min_coverage"] = gap
    for z in zones:
        if z.min_cameras is not None:
            gap = 1.0 - _zone_k_fraction(coverage, columns, z, z.min_cameras)
            if gap > 1e-12:
                out[f"zone {z.name}: min_cameras"] = gap
        px = z.px_per_m
        if px is not None:
            gap = z.dori_probability - coverage.zone_density_share(z, px, columns)
            if gap > 1e-12:
                out[f"zone {z.name}: dori"] = gap
    return out


class ShortfallTables:
    """The room's geometric requirements as arrays over every candidate of a coverage map, to
    evaluate `shortfalls`' total for a set and for a set plus each candidate at once (the repair's
    inner loop): the same shares as `CoverageMap`'s queries (tests compare them)."""

    def __init__(self, coverage: CoverageMap, requirements: Requirements, zones: Sequence[Zone]):
        self.sees = np.asarray(coverage.sees, dtype=np.int32)
        self.w = coverage.grid.weights
        self.req = requirements
        #: (weights normalised, sees (P_z, K), threshold) per zone min_cameras / density requirement
        self.zone_k: list[tuple[np.ndarray, np.ndarray, int]] = []
        self.zone_px: list[tuple[np.ndarray, np.ndarray, float]] = []
        for z in zones:
            if z.min_cameras is None and z.px_per_m is None:
                continue
            mask = coverage.grid.zone_mask(z)
            wz = coverage.grid.weights[mask]
            wz = wz / wz.sum() if wz.sum() > 0.0 else np.full(len(wz), 1.0 / max(len(wz), 1))
            if z.min_cameras is not None:
                self.zone_k.append((wz, self.sees[mask], z.min_cameras))
            if z.px_per_m is not None:
                ok = (coverage.density[mask] >= z.px_per_m).astype(np.int32)
                self.zone_px.append((wz, ok, z.dori_probability))

    def adding(self, rest: np.ndarray) -> np.ndarray:
        """(K,) the total shortfall of `rest` plus candidate b, for every b."""
        rest = np.asarray(rest, dtype=int)
        total = np.zeros(self.sees.shape[1])

        def gap(x: np.ndarray) -> np.ndarray:
            return np.where(x > 1e-12, x, 0.0)

        counts = self.sees[:, rest].sum(axis=1)[:, None] + self.sees  # (P, K)
        r = self.req
        if r.max_blind_fraction is not None:
            total += gap(self.w @ (counts == 0) - r.max_blind_fraction)
        if r.min_coverage is not None:
            total += gap(r.min_coverage.fraction - self.w @ (counts >= r.min_coverage.cameras))
        for wz, sees, k in self.zone_k:
            c = sees[:, rest].sum(axis=1)[:, None] + sees
            total += gap(1.0 - wz @ (c >= k))
        for wz, ok, prob in self.zone_px:
            c = ok[:, rest].sum(axis=1)[:, None] + ok
            total += gap(prob - wz @ (c > 0))
        return total

    def total(self, selection: np.ndarray) -> float:
        """The total shortfall of one set."""
        sel = np.asarray(selection, dtype=int)
        return float(self.adding(sel[:-1])[sel[-1]]) if len(sel) else math.inf


def repair(
    model: InformationModel,
    coverage: CoverageMap,
    selection: Sequence[int] | np.ndarray,
    max_swaps: int = 50,
    tables: ShortfallTables | None = None,
) -> np.ndarray:
    """Swap cameras of `selection` (one for one, at most one per physical mount) while that lowers
    the total shortfall of the room's geometric requirements, the best swap first (ties: the higher
    objective); returns the selection (unchanged when it meets them or no swap helps)."""
    room = model.room
    tab = tables or ShortfallTables(coverage, room.requirements, room.zones)
    sel = np.sort(np.asarray(selection, dtype=int))
    total = tab.total(sel)
    for _ in range(max_swaps):
        if total <= 0:
            break
        best: tuple[float, float, np.ndarray] | None = None
        for a in range(len(sel)):
            rest = np.delete(sel, a)
            t = tab.adding(rest)
            t[np.isin(model.site_of, model.site_of[rest])] = np.inf  # one camera per mount
            t[sel] = np.inf
            low = float(t.min())
            if not low < total - 1e-12 or (best is not None and low > best[0] + 1e-12):
                continue
            for b in np.flatnonzero(t <= low + 1e-12):
                trial = np.sort(np.append(rest, b))
                key = (low, -model.objective(trial))
                if best is None or key < best[:2]:
                    best = (key[0], key[1], trial)
        if best is None:
            break
        total, sel = best[0], best[2]
    return sel


def total_shortfall(
    model: InformationModel, coverage: CoverageMap, selection: Sequence[int] | np.ndarray
) -> float:
    """The sum of `shortfalls` of the room's requirements (0: the set meets them all)."""
    room = model.room
    return float(sum(shortfalls(coverage, room.requirements, room.zones, selection).values()))


def keeper(
    model: InformationModel,
    coverage: CoverageMap,
    start: Sequence[int] | np.ndarray,
    tables: ShortfallTables | None = None,
) -> Callable[[np.ndarray], bool]:
    """The `keep` test of `placement.improve_by_swaps`: a swap may not raise the total shortfall
    above that of `start` (so a set that meets the requirements keeps meeting them)."""
    room = model.room
    tab = tables or ShortfallTables(coverage, room.requirements, room.zones)
    limit = tab.total(np.asarray(start, dtype=int)) + 1e-12
    return lambda trial: tab.total(trial) <= limit


@dataclass(frozen=True, eq=False)
class CoverageGuard:
    """The geometric requirements as a `placement.Guard`: `repair` after rounding, `keeper` for
    the swaps (`placement.select_cameras(..., guard=CoverageGuard.of(model, candidate_coverage(model)))`)."""

    coverage: CoverageMap
    tables: ShortfallTables

    @classmethod
    def of(cls, model: InformationModel, coverage: CoverageMap) -> CoverageGuard:
        room = model.room
        return cls(coverage, ShortfallTables(coverage, room.requirements, room.zones))

    def repair(self, model: InformationModel, selection: np.ndarray) -> np.ndarray:
        return repair(model, self.coverage, selection, tables=self.tables)

    def keeper(self, model: InformationModel, start: np.ndarray) -> Callable[[np.ndarray], bool]:
        return keeper(model, self.coverage, start, tables=self.tables)
