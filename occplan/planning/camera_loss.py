"""Losing one camera (issue 14; docs/planner.md, "Camera loss"): the N-1 table of a deployment and
the `survive_camera_loss` requirement.

The losses are ranked by the information model (`placement.loss_ranking`: the predicted RMSE
without each camera, worst first). The deployment without a camera is simulated on the same runs
as the deployment (common random numbers: run r sees the same world) at every crowd size.

- `survive_camera_loss`: the `LOSSES_SIMULATED` worst losses are simulated and must meet every
  requirement; the others are confirmed by the model's ranking (they hurt less than a loss that was
  simulated and met) and by their static coverage, which is exact.
- The N-1 table of the recommendation: every loss is simulated when the deployment has at most
  `ALL_LOSSES_SIMULATED_UP_TO` cameras; beyond that the worst `LOSSES_SIMULATED`, the rest by the
  ranking. A loss in the table gets `min_runs` runs, and two more at a time only while its mean
  is at or below the target and its verdict (meets or misses, by the plan's confidence bounds) is
  undecided, up to the recommendation's runs: the table's precision is what its verdict needs.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import replace

from occplan.engine.stats import t_interval
from occplan.planning.configuration import Configuration
from occplan.planning.evaluate import EvalRequest, Samples
from occplan.planning.guarantees import CameraLoss
from occplan.planning.race import Race

__all__ = ["ALL_LOSSES_SIMULATED_UP_TO", "LOSSES_SIMULATED", "LossCheck"]

#: Worst losses (by the information model) simulated for `survive_camera_loss`.
LOSSES_SIMULATED = 2
#: The N-1 table simulates every loss of a deployment of at most this many cameras.
ALL_LOSSES_SIMULATED_UP_TO = 6

Ranking = Callable[[tuple[str, ...]], Sequence[tuple[str, float]]]


class LossCheck:
    """The camera losses of configurations raced by `race` (runs cached per camera set and runs).

    `rank(ids)` -> [(camera id, predicted RMSE without it)], worst first. Calling the check on a
    configuration answers `survive_camera_loss`; `known(c)` is that answer when it was computed for
    c's current runs (None otherwise); `table(c)` is the N-1 table."""

    def __init__(self, race: Race, rank: Ranking) -> None:
        self.race, self.rank = race, rank
        self._runs: dict[tuple, Samples] = {}
        self._answers: dict[tuple, bool] = {}

    def _key(self, c: Configuration) -> tuple:
        runs = tuple(sorted((m, s.runs) for m, s in c.refined.items()))
        return (c.mounts, c.prior.spec, runs)

    def _simulate(self, c: Configuration, cameras: Sequence[str]) -> dict[str, dict[int, Samples]]:
        """{camera: {crowd size: runs without it}}, one evaluator call for all."""
        f = self.race.effort
        todo = []
        for cam in cameras:
            rest = tuple(i for i in c.mounts if i != cam)
            for m, s in sorted(c.refined.items()):
                key = (rest, c.prior.spec, m, s.runs)
                if key not in self._runs:
                    todo.append(
                        (key, EvalRequest(rest, c.prior.spec, m, f.particles, f.steps, s.runs))
                    )
        if todo:
            for (key, _), out in zip(
                todo, self.race.evaluator(self.race.room, [r for _, r in todo]), strict=True
            ):
                self._runs[key] = out
        res: dict[str, dict[int, Samples]] = {}
        for cam in cameras:
            rest = tuple(i for i in c.mounts if i != cam)
            res[cam] = {
                m: self._runs[(rest, c.prior.spec, m, s.runs)] for m, s in c.refined.items()
            }
        return res

    def _meets(self, rest: tuple[str, ...], results: dict[int, Samples] | None) -> bool:
        race, j = self.race, self.race.judge
        if j is not None and not j.geometric_ok(rest):
            return False
        if results is None:
            return True
        if any(s.bounds(race.confidence)[1] > race.target for s in results.values()):
            return False
        return j is None or j.simulated_ok(results)

    def _decided(self, results: dict[int, Samples], runs: dict[int, int]) -> bool:
        """No more runs for this loss in the N-1 table: its mean RMSE_tr is above the target at
        some crowd size (it is not shown to meet, and more runs would have to pull the mean below
        the target by more than the bound's margin to change that), or at every crowd size
        RMSE_tr's one-sided bounds lie on one side of the target (or the deployment's runs are
        reached), and so do the other required simulated values'."""
        race, j = self.race, self.race.judge
        if any(s.mean > race.target for s in results.values()):
            return True
        for m, s in results.items():
            lo, hi = s.bounds(race.confidence)
            if lo <= race.target < hi and s.runs < runs[m]:
                return False
        if j is None or not j.extra:
            return True
        return all(j.decided({m: s}, runs[m]) for m, s in results.items())

    def _simulate_until_decided(
        self, c: Configuration, cameras: Sequence[str]
    ) -> dict[str, dict[int, Samples]]:
        """{camera: {crowd size: runs without it}} for the N-1 table: `min_runs` runs first, then
        two more at a time for the losses still undecided (`_decided`), at most the deployment's
        runs at each crowd size (common random numbers: run r is the deployment's run r). A loss
        already simulated on all of the deployment's runs (the `survive_camera_loss` check) is
        reused as it is."""
        full = {m: s.runs for m, s in c.refined.items()}
        res: dict[str, dict[int, Samples]] = {}
        runs: dict[str, int] = {}
        for cam in cameras:
            rest = tuple(i for i in c.mounts if i != cam)
            keys = [(rest, c.prior.spec, m, k) for m, k in sorted(full.items())]
            if all(k in self._runs for k in keys):
                res[cam] = {k[2]: self._runs[k] for k in keys}
            else:
                runs[cam] = self.race.effort.min_runs
        while runs:
            todo = []
            for cam, k in runs.items():
                rest = tuple(i for i in c.mounts if i != cam)
                for m, cap in sorted(full.items()):
                    todo.append(
                        (cam, m, EvalRequest(rest, c.prior.spec, m, *self._effort(min(k, cap))))
                    )
            out = self.race.evaluator(self.race.room, [r for _, _, r in todo])
            for (cam, m, req), s in zip(todo, out, strict=True):
                res.setdefault(cam, {})[m] = s
                self._runs[(req.cameras, c.prior.spec, m, req.runs)] = s
            runs = {
                cam: k + 2
                for cam, k in runs.items()
                if not self._decided(res[cam], full) and k < max(full.values())
            }
        return {cam: res[cam] for cam in cameras}

    def _effort(self, runs: int) -> tuple[int, int, int]:
        f = self.race.effort
        return (f.particles, f.steps, runs)

    def _rows(
        self, c: Configuration, n_simulated: int, until_decided: bool = False
    ) -> tuple[CameraLoss, ...]:
        ranking = list(self.rank(c.mounts))
        cams = [cam for cam, _ in ranking[:n_simulated]]
        sim = self._simulate_until_decided(c, cams) if until_decided else self._simulate(c, cams)
        rows = []
        for cam, predicted in ranking:
            rest = tuple(i for i in c.mounts if i != cam)
            results = sim.get(cam)
            rows.append(_row(cam, predicted, results, self._meets(rest, results), self.race))
        all_simulated_met = all(r.meets for r in rows if r.simulated)
        return tuple(
            r if r.simulated else _replace_meets(r, r.meets and all_simulated_met) for r in rows
        )

    def __call__(self, c: Configuration) -> bool:
        key = self._key(c)
        if key not in self._answers:
            if c.n_cameras < 2:
                self._answers[key] = False
            else:
                self._answers[key] = all(r.meets for r in self._rows(c, LOSSES_SIMULATED))
        return self._answers[key]

    def known(self, c: Configuration) -> bool | None:
        return self._answers.get(self._key(c))

    def table(self, c: Configuration) -> tuple[CameraLoss, ...]:
        """The N-1 table of c, worst loss (by the model) first."""
        if c.n_cameras < 2 or not c.refined:
            return ()
        n = c.n_cameras if c.n_cameras <= ALL_LOSSES_SIMULATED_UP_TO else LOSSES_SIMULATED
        return self._rows(c, n, until_decided=True)


def _row(
    cam: str,
    predicted: float,
    results: dict[int, Samples] | None,
    meets: bool,
    race: Race,
) -> CameraLoss:
    nan = math.nan
    if results is None:
        return CameraLoss(cam, nan, nan, nan, nan, nan, nan, meets, False, predicted)
    # the worst crowd size by the upper bound of RMSE_tr
    m = max(results, key=lambda k: (results[k].bounds(race.confidence)[1], k))
    s = results[m]
    lo, hi = s.ci95()
    p = s.metric("p95_error")
    if len(p) >= 1:
        pi = t_interval(p, 0.95)
        p95, plo, phi = pi.mean, pi.lower, pi.upper
    else:
        p95 = plo = phi = nan
    return CameraLoss(cam, s.mean, lo, hi, p95, plo, phi, meets, True, predicted)


def _replace_meets(r: CameraLoss, meets: bool) -> CameraLoss:
    return replace(r, meets=meets)
