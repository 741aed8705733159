"""The plan as JSON: the document the plan command prints and report.json (docs/planner.md,
"JSON"). Prior modes print as `str(spec)` (`sigma-v=8`), as the track command takes them; the
advice as `output.words` words it; non-finite numbers become null.
"""

from __future__ import annotations

import json
import math
from typing import Any

from occplan.output.words import API_WORDING, Wording
from occplan.planning.configuration import Configuration
from occplan.planning.guarantees import CameraLoss, Guarantee
from occplan.planning.plan import Plan

__all__ = [
    "config_dict",
    "deployment_rows",
    "guarantee_dict",
    "placement_rows",
    "plan_json",
    "plan_to_dict",
]


def _finite(x: float | None) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


def _pair(p: tuple[float, float]) -> list[float | None]:
    return [_finite(p[0]), _finite(p[1])]


def config_dict(plan: Plan, c: Configuration) -> dict[str, Any]:
    """One configuration: cost, status, and its results at the worst crowd size and by crowd."""
    m, s, ub = c.worst(plan.confidence)
    return {
        "cameras": c.n_cameras,
        "mounts": list(c.mounts),
        "camera_sources": list(c.cameras.sources),
        "prior_mode": str(c.prior.spec),
        "cost": c.cost,
        "camera_cost": c.cameras.camera_cost,
        "prior_cost": c.prior.cost(c.n_cameras),
        "stage": c.stage,
        "status": c.status.value,
        "note": c.note,
        "occluders": m,
        "rmse_tr": s.mean if s.rmse_tr else None,
        "rmse_tr_ci95": _pair(s.ci95()) if s.rmse_tr else None,
        "rmse_tr_upper": _finite(ub),
        "rmse_occ": _finite(s.mean_occ),
        "runs": s.runs,
        "predicted_rmse": c.cameras.predicted_rmse,
        "by_crowd": [
            {
                "occluders": k,
                "runs": v.runs,
                "rmse_tr": v.mean,
                "rmse_tr_ci95": _pair(v.ci95()),
                "rmse_tr_upper": _finite(v.bounds(plan.confidence)[1]),
                "rmse_occ": _finite(v.mean_occ),
                "rmse_tr_runs": list(v.rmse_tr),
            }
            for k, v in sorted(c.results().items())
        ],
    }


_SUMMARY_KEYS = (
    "cameras",
    "mounts",
    "prior_mode",
    "cost",
    "rmse_tr",
    "rmse_tr_ci95",
    "rmse_tr_upper",
    "occluders",
    "runs",
    "predicted_rmse",
    "by_crowd",
)


def _summary(plan: Plan, c: Configuration | None) -> dict[str, Any] | None:
    """The recommendation's (or a neighbour's) fields."""
    if c is None:
        return None
    d = config_dict(plan, c)
    return {k: d[k] for k in _SUMMARY_KEYS}


def _fidelity_settings(plan: Plan) -> dict[str, Any]:
    f = plan.fidelity.planner
    return {
        "screen": {"particles": f.screen_particles, "steps": f.screen_steps, "runs": f.screen_runs},
        "refine": {
            "particles": f.particles,
            "steps": f.steps,
            "min_runs": f.min_runs,
            "max_runs": f.max_runs,
            "tight": f.tight,
        },
    }


def _pareto(plan: Plan) -> list[dict[str, Any]]:
    return [
        {
            "cameras": c.n_cameras,
            "mounts": list(c.mounts),
            "prior_mode": str(c.prior.spec),
            "cost": c.cost,
            "rmse_tr": c.worst_mean(),
            "stage": c.stage,
        }
        for c in plan.pareto
    ]


def _required(plan: Plan) -> list[dict[str, Any]]:
    return [
        {
            "cameras": r.n_cameras,
            "mounts": list(r.mounts),
            "rmse_occ_needed": r.rmse_occ_needed,
            "no_priors_needed": r.no_priors_needed,
            "rmse_max": _finite(r.rmse_max),
            "curve": [list(p) for p in r.curve],
        }
        for r in plan.required
    ]


def _placement(plan: Plan) -> list[dict[str, Any]]:
    return [
        {
            "cameras": n,
            "mounts": list(s.mount_ids),
            "objective": s.value,
            "bound": s.bound,
            "gap": s.gap,
            "rounded_objective": s.rounded_value,
            "swaps": s.swaps,
            "predicted_rmse": plan.model.predicted_rmse(s.indices),
        }
        for n, s in sorted(plan.selections.items())
    ]


def _prediction(plan: Plan) -> dict[str, float]:
    out: dict[str, float] = {}
    for spec, q in plan.prediction.items():
        out[f"spearman[{spec}]"] = q.spearman
        out[f"ratio[{spec}]"] = q.ratio
    return out


def _requirements(plan: Plan) -> dict[str, Any]:
    r = plan.requirements
    cov = r.min_coverage
    return {
        "target_rmse": r.target_rmse,
        "p95_error": r.p95_error,
        "max_blind_fraction": r.max_blind_fraction,
        "min_coverage": None if cov is None else {"cameras": cov.cameras, "fraction": cov.fraction},
        "survive_camera_loss": r.survive_camera_loss,
        "max_track_loss": r.max_track_loss,
        "track_loss_distance": r.track_loss_distance,
    }


def guarantee_dict(g: Guarantee) -> dict[str, Any]:
    """One guarantee: what is required, the value, its interval, the judged bound and margin."""
    return {
        "requirement": g.requirement,
        "kind": g.kind,
        "zone": g.zone or None,
        "sense": g.sense.value,
        "required": g.required,
        "value": _finite(g.value),
        "lower": _finite(g.lower),
        "upper": _finite(g.upper),
        "judged": _finite(g.judged),
        "margin": _finite(g.margin),
        "unit": g.unit,
        "simulated": g.simulated,
        "met": g.met,
        "binding": g.binding,
    }


def _camera_loss(loss: CameraLoss) -> dict[str, Any]:
    return {
        "camera": loss.camera,
        "rmse_tr": _finite(loss.rmse_tr),
        "rmse_tr_ci95": [_finite(loss.rmse_lower), _finite(loss.rmse_upper)],
        "p95_error": _finite(loss.p95_error),
        "p95_error_ci95": [_finite(loss.p95_lower), _finite(loss.p95_upper)],
        "predicted_rmse": _finite(loss.predicted_rmse),
        "meets": loss.meets,
        "simulated": loss.simulated,
    }


def deployment_rows(plan: Plan) -> list[dict[str, Any]]:
    """The chosen option per camera: its camera id, the physical mount (site), the catalogue model
    (id and name; "" for the room's default model), heading (degrees CCW from +x) and height."""
    ch = plan.chosen
    if ch is None:
        return []
    rows = []
    for cid in ch.mounts:
        m = plan.room.mount(cid)
        rows.append(
            {
                "camera": cid,
                "mount": m.site_id,
                "model_id": m.model.model_id,
                "model_name": m.model.name,
                "heading_deg": round(math.degrees(m.heading), 6),
                "height": m.model.height,
            }
        )
    return rows


def plan_to_dict(plan: Plan, wording: Wording = API_WORDING) -> dict[str, Any]:
    """The plan as the plain dict of the plan command's JSON (docs/planner.md, "JSON"). A plan
    with requirements beyond RMSE_tr, zones or mount options adds `requirements`, `guarantees`,
    `binding`, `camera_loss` and `deployment` (a plain plan stays the document it was)."""
    room = plan.room
    out = {
        "room": room.name,
        "room_file": room.source,
        "units": room.units,
        "currency": room.costs.currency,
        "target_rmse": plan.target_rmse,
        "occluders": list(plan.crowd_levels),
        "confidence": plan.confidence,
        "fidelity": plan.fidelity.name,
        "fidelity_settings": _fidelity_settings(plan),
        "tracker": plan.tracker,
        "feasible": plan.feasible,
        "recommendation": _summary(plan, plan.recommendation),
        "best_achievable": _summary(plan, plan.best_achievable),
        "needed": [wording.advice_text(a, room.units) for a in plan.advice],
        "one_camera_less": _summary(plan, plan.neighbours.one_less),
        "one_camera_more": _summary(plan, plan.neighbours.one_more),
        "configurations": [config_dict(plan, c) for c in plan.configurations],
        "pareto": _pareto(plan),
        "sensitivity": [config_dict(plan, c) for c in plan.sensitivity],
        "required_rmse_occ": _required(plan),
        "placement": _placement(plan),
        "prediction": _prediction(plan),
        "seconds": plan.seconds,
        "runs_computed": plan.runs_computed,
        "runs_cached": plan.runs_cached,
    }
    if plan.has_requirements:
        binding = plan.binding
        out |= {
            "requirements": _requirements(plan),
            "guarantees": [guarantee_dict(g) for g in plan.guarantees],
            "binding": None if binding is None else binding.requirement,
            "camera_loss": [_camera_loss(x) for x in plan.camera_loss],
            "deployment": deployment_rows(plan),
        }
    return out


def _json_clean(obj: Any) -> Any:
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {str(k): _json_clean(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_json_clean(v) for v in obj]
    return obj


def plan_json(plan: Plan, wording: Wording = API_WORDING) -> str:
    """The plan as JSON text (non-finite numbers become null)."""
    return json.dumps(_json_clean(plan_to_dict(plan, wording)), indent=2)


def placement_rows(plan: Plan) -> list[dict[str, Any]]:
    """The chosen cameras: mount id, x, y, heading (degrees CCW from +x), FOV (degrees); in a room
    with mounting heights also height (room units) and tilt_deg (below horizontal)."""
    ch = plan.chosen
    if ch is None:
        return []
    rows = []
    for mid in ch.mounts:
        m = plan.room.mount(mid)
        rows.append(
            {
                "mount": m.id,
                "x": m.position[0],
                "y": m.position[1],
                "heading_deg": round(math.degrees(m.heading), 6),
                "fov_deg": m.model.fov_deg,
            }
        )
        if not plan.room.is_2d:
            rows[-1] |= {"height": m.model.height, "tilt_deg": m.model.tilt_deg}
    return rows
