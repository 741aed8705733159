"""Judging a configuration against the room's requirements (issue 14; docs/planner.md,
"Requirements").

Every requirement is one `Check`. A simulated one (RMSE_tr, P95 error, track loss, a zone's RMSE, P95
or DORI probability) is judged at every crowd size evaluated by its own one-sided confidence bound
at the plan's confidence (`Samples.metric_interval`: the upper bound of an error, the lower bound of
a probability); the worst crowd size is the one reported. A geometric one (blind floor, K-coverage,
a zone's minimum camera count) is read off the static coverage of the camera set
(`occplan.model.coverage.coverage_summary`) and is exact for its grid. The blind share and 1..3-
coverage are always reported, required or not.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, replace
from typing import Any

from occplan.model.coverage import CoverageMap, coverage_map
from occplan.model.requirements import Requirements, default_track_loss_distance
from occplan.model.room import Room
from occplan.planning.evaluate import Samples
from occplan.planning.guarantees import Guarantee, Sense

__all__ = ["REPORTED_K", "Check", "Judge", "checks_of", "mark_binding"]

#: K-coverage shares always reported (K = 1 is the complement of the blind share).
REPORTED_K = (1, 2, 3)


@dataclass(frozen=True)
class Check:
    """One requirement to judge (required None: reported only). `k`: the K of a K-coverage."""

    kind: str
    requirement: str
    sense: Sense
    required: float | None
    unit: str = ""
    zone: str = ""
    simulated: bool = True
    k: int = 0


def checks_of(room: Room, req: Requirements) -> tuple[Check, ...]:
    """The checks of `req` (target_rmse already set: the CLI's override) and the room's zones."""
    u = room.units
    dist = req.track_loss_distance or default_track_loss_distance(room.crowd.diameter)
    out = [
        Check("rmse_tr", "RMSE_tr", Sense.AT_MOST, req.target_rmse, u),
        Check("p95_error", "P95 error", Sense.AT_MOST, req.p95_error, u),
        Check(
            "track_loss", f"track loss (error > {dist:g} {u})", Sense.AT_MOST, req.max_track_loss
        ),
        Check(
            "blind_fraction", "blind floor", Sense.AT_MOST, req.max_blind_fraction, simulated=False
        ),
    ]
    cov = req.min_coverage
    ks = sorted(set(REPORTED_K) | ({cov.cameras} if cov is not None else set()))
    for k in ks:
        need = cov.fraction if cov is not None and cov.cameras == k else None
        out.append(Check("k_coverage", f"{k}-coverage", Sense.AT_LEAST, need, simulated=False, k=k))
    for z in room.zones:
        name = f"zone '{z.name}'"
        out.append(Check("zone_rmse", f"{name} RMSE", Sense.AT_MOST, z.max_rmse, u, z.name))
        out.append(Check("zone_p95", f"{name} P95 error", Sense.AT_MOST, z.p95_error, u, z.name))
        if z.min_cameras is not None:
            out.append(
                Check(
                    "zone_min_cameras",
                    f"{name} cameras everywhere",
                    Sense.AT_LEAST,
                    float(z.min_cameras),
                    zone=z.name,
                    simulated=False,
                )
            )
        px = z.px_per_m
        if px is not None:
            word = f"DORI {z.dori} ({px:g} px/m)" if z.dori else f"{px:g} px/m"
            out.append(
                Check(
                    "zone_dori",
                    f"{name} {word}",
                    Sense.AT_LEAST,
                    z.dori_probability,
                    zone=z.name,
                )
            )
    return tuple(out)


def mark_binding(gs: Iterable[Guarantee]) -> tuple[Guarantee, ...]:
    """The guarantees with `binding` set on the required one of smallest relative margin."""
    gs = tuple(gs)
    req = [i for i, g in enumerate(gs) if g.required is not None and math.isfinite(g.margin)]
    if not req:
        return gs
    b = min(req, key=lambda i: (gs[i].relative_margin, i))
    return tuple(replace(g, binding=(i == b)) for i, g in enumerate(gs))


def _simulated(c: Check, results: Mapping[int, Samples], confidence: float) -> Guarantee:
    """The guarantee of a simulated check at its worst crowd size (NaN when no run has it)."""
    rows = [s.metric_interval(c.kind, confidence, c.zone) for _, s in sorted(results.items())]
    rows = [r for r in rows if math.isfinite(r[0])]
    if not rows:
        mean = lo = hi = math.nan
    elif c.sense is Sense.AT_MOST:
        mean, lo, hi = max(rows, key=lambda r: (r[2], r[0]))
    else:
        mean, lo, hi = min(rows, key=lambda r: (r[1], r[0]))
    if c.kind == "zone_dori":
        hi = min(hi, 1.0)
    return Guarantee(c.requirement, c.kind, c.sense, c.required, mean, lo, hi, c.unit, c.zone)


def _geometric(c: Check, summary: Any) -> Guarantee:
    """The guarantee of a geometric check from a `CoverageSummary`."""
    if c.kind == "blind_fraction":
        v = float(summary.blind_fraction)
    elif c.kind == "k_coverage":
        v = float(summary.k_fractions.get(c.k, math.nan))
    else:  # zone_min_cameras
        v = float(summary.zones[c.zone][0])
    return Guarantee(
        c.requirement, c.kind, c.sense, c.required, v, v, v, c.unit, c.zone, simulated=False
    )


class Judge:
    """Judges camera sets and their runs against `checks` at level `confidence`.

    `coverage(ids)` gives the `CoverageSummary` of a camera set (computed once per set; default
    `occplan.model.coverage.coverage_summary` on `room`)."""

    def __init__(
        self,
        room: Room,
        checks: Sequence[Check],
        confidence: float,
        coverage: Callable[[tuple[str, ...]], Any] | None = None,
    ) -> None:
        self.room, self.checks, self.confidence = room, tuple(checks), confidence
        self._coverage_fn = coverage
        self._coverage: dict[tuple[str, ...], Any] = {}
        self._map: CoverageMap | None = None
        #: Where the coverage map of all the room's mounts comes from when set (the planner's
        #: `Placer.coverage_map`, which keeps it in the results store); else it is built here.
        self.map_source: Callable[[], CoverageMap] | None = None

    @property
    def required(self) -> tuple[Check, ...]:
        return tuple(c for c in self.checks if c.required is not None)

    @property
    def extra(self) -> bool:
        """True when something beyond RMSE_tr is required (else the race is today's race)."""
        return any(c.kind != "rmse_tr" for c in self.required)

    @property
    def geometric_required(self) -> bool:
        return any(not c.simulated for c in self.required)

    def coverage(self, ids: Sequence[str]) -> Any:
        """The `CoverageSummary` of a camera set (the K of every K-coverage check), from one
        coverage map of all the room's mounts built on first use."""
        key = tuple(ids)
        if key not in self._coverage:
            fn = self._coverage_fn
            if fn is None:
                if self._map is None:
                    src = self.map_source
                    self._map = (
                        coverage_map(self.room, self.room.mount_ids) if src is None else src()
                    )
                ks = sorted({c.k for c in self.checks if c.kind == "k_coverage"} | {1})
                self._coverage[key] = self._map.summary(self._map.index(key), ks=ks)
            else:
                self._coverage[key] = fn(key)
        return self._coverage[key]

    def geometric(self, ids: Sequence[str], only_required: bool = False) -> list[Guarantee]:
        checks = [c for c in self.checks if not c.simulated]
        if only_required:
            checks = [c for c in checks if c.required is not None]
        if not checks:
            return []
        summary = self.coverage(ids)
        return [_geometric(c, summary) for c in checks]

    def simulated(
        self, results: Mapping[int, Samples], only_required: bool = False
    ) -> list[Guarantee]:
        return [
            _simulated(c, results, self.confidence)
            for c in self.checks
            if c.simulated and (c.required is not None or not only_required)
        ]

    def geometric_ok(self, ids: Sequence[str]) -> bool:
        return all(g.met for g in self.geometric(ids, only_required=True))

    def simulated_ok(self, results: Mapping[int, Samples]) -> bool:
        return bool(results) and all(g.met for g in self.simulated(results, only_required=True))

    def failures(self, ids: Sequence[str], results: Mapping[int, Samples]) -> list[str]:
        """The requirements missed, in words (empty when every one holds)."""
        gs = self.geometric(ids, True) + (self.simulated(results, True) if results else [])
        return [g.requirement for g in gs if not g.met]

    def guarantees(
        self, ids: Sequence[str], results: Mapping[int, Samples]
    ) -> tuple[Guarantee, ...]:
        """Every check of a camera set with its runs, the binding one marked."""
        return mark_binding(self.simulated(results) + self.geometric(ids))

    def no_worse(self, a: Samples, b: Samples) -> bool:
        """a's mean is no worse than b's by every required simulated value but RMSE_tr."""
        for c in self.required:
            if not c.simulated or c.kind == "rmse_tr":
                continue
            ma = a.metric_interval(c.kind, self.confidence, c.zone)[0]
            mb = b.metric_interval(c.kind, self.confidence, c.zone)[0]
            if not (math.isfinite(ma) and math.isfinite(mb)):
                return False
            if (ma > mb) if c.sense is Sense.AT_MOST else (ma < mb):
                return False
        return True

    def decided(self, results: Mapping[int, Samples], max_runs: int) -> bool:
        """False while a required simulated value's one-sided bounds straddle its requirement at
        some crowd size and that crowd size has runs to spare."""
        for c in self.required:
            if not c.simulated or c.kind == "rmse_tr":
                continue
            for s in results.values():
                _, lo, hi = s.metric_interval(c.kind, self.confidence, c.zone)
                assert c.required is not None
                if lo <= c.required < hi and s.runs < max_runs:
                    return False
        return True

    def clearly_missed(self, results: Mapping[int, Samples], slack: float = 0.0) -> list[str]:
        """The required simulated values (but RMSE_tr) that `results` clearly miss, by the bound on
        the far side: an error whose lower bound exceeds its requirement x (1 + `slack`) (short
        screening runs overstate errors, as for RMSE_tr), a share whose upper bound is below its
        requirement (a DORI share is a property of the world and the cameras, not of the filter's
        length, so no slack). Used to drop configurations at screening."""
        out = []
        for c in self.required:
            if not c.simulated or c.kind == "rmse_tr":
                continue
            assert c.required is not None
            for s in results.values():
                _, lo, hi = s.metric_interval(c.kind, self.confidence, c.zone)
                if (c.sense is Sense.AT_MOST and lo > c.required * (1.0 + slack)) or (
                    c.sense is Sense.AT_LEAST and hi < c.required
                ):
                    out.append(c.requirement)
                    break
        return out

    def undecided(self, results: Mapping[int, Samples]) -> list[str]:
        """The required simulated values (but RMSE_tr) whose bounds straddle their requirement at
        some crowd size, in words (whatever the runs: `decided` adds the runs to spare)."""
        out = []
        for c in self.required:
            if not c.simulated or c.kind == "rmse_tr":
                continue
            assert c.required is not None
            for s in results.values():
                _, lo, hi = s.metric_interval(c.kind, self.confidence, c.zone)
                if not (math.isfinite(lo) and math.isfinite(hi)) or lo <= c.required < hi:
                    out.append(c.requirement)
                    break
        return out
